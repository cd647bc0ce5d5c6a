//! `tjunction-app`: the interactive sandbox viewer. Without `--screenshot`
//! it opens a window; with it, it renders the scene after `--steps` steps
//! headless to a PNG and exits. Without `--ego` or `--compare` it opens on
//! the first screen: compare mode, `ego_liu2022` beside `ego_ours`, among the
//! learned social set `meta`, playing.

use anyhow::{Result, anyhow};
use clap::Parser;
use tjunction_app::cli::Cli;
use tjunction_app::{SandboxApp, screenshot};

fn main() -> Result<()> {
    tjunction_app::process::own_the_threads();
    let cli = Cli::parse();
    let options = cli.options()?;
    let mut app = SandboxApp::new(options);
    for e in app.runner().errors() {
        eprintln!("warning: {e}");
    }
    match &cli.screenshot {
        Some(path) => {
            let mut taken = 0;
            while taken < cli.steps && app.runner_mut().step_once() {
                taken += 1;
            }
            if taken < cli.steps {
                eprintln!("the episode ended after {taken} of {} steps", cli.steps);
            }
            app.select(cli.inspect);
            let (w, h) = cli.size;
            screenshot::save_png(app, w, h, path)?;
            println!("wrote {} ({w}x{h}, step {taken})", path.display());
            Ok(())
        }
        None => {
            app.select(cli.inspect);
            let start = std::time::Instant::now();
            app.set_clock(Box::new(move || start.elapsed().as_secs_f64()));
            run_window(app)
        }
    }
}

/// The window's app: the sandbox's frame inside eframe.
struct Window(SandboxApp);

impl eframe::App for Window {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        self.0.ui(ui);
    }
}

fn run_window(app: SandboxApp) -> Result<()> {
    let options = eframe::NativeOptions {
        viewport: egui::ViewportBuilder::default()
            .with_title("tjunction: uncontrolled T-intersection sandbox")
            .with_inner_size([1280.0, 760.0])
            .with_min_inner_size([800.0, 500.0]),
        ..Default::default()
    };
    eframe::run_native("tjunction", options, Box::new(move |_cc| Ok(Box::new(Window(app)))))
        .map_err(|e| anyhow!("cannot open the window: {e}"))
}
