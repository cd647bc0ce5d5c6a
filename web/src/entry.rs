//! The browser entry (wasm32 only): [`start`] fetches the shipped
//! checkpoints and runs eframe's web runner on the page's canvas with the app
//! built from the URL query and those checkpoints; [`tjunction_status`],
//! [`tjunction_set_beta`] and [`tjunction_bench_simulation`] are the page's
//! hooks (the page puts them on `window`). A panic shows its message
//! in the page's `#error` element.

use crate::query::{self, Backend};
use crate::shipped::{self, Fetched};
use crate::status::{self, PageInfo};
use std::cell::RefCell;
use std::rc::Rc;
use tjunction_app::command::Command;
use tjunction_app::runner::Runner;
use tjunction_app::{AppOptions, SandboxApp};
use wasm_bindgen::JsCast;
use wasm_bindgen::prelude::*;

/// The app and what the page knows about it, shared by the frame and the hooks.
struct Page {
    app: SandboxApp,
    /// The options the app started with (the benchmark's scene).
    options: AppOptions,
    info: PageInfo,
    pending: Vec<Command>,
    ctx: Option<egui::Context>,
}

thread_local! {
    static PAGE: RefCell<Option<Rc<RefCell<Page>>>> = const { RefCell::new(None) };
    static RUNNER: RefCell<Option<eframe::WebRunner>> = const { RefCell::new(None) };
}

/// The frame: the page's β requests, then the sandbox's own frame.
struct WebApp(Rc<RefCell<Page>>);

impl eframe::App for WebApp {
    fn ui(&mut self, ui: &mut egui::Ui, _frame: &mut eframe::Frame) {
        let mut page = self.0.borrow_mut();
        let page = &mut *page;
        for cmd in std::mem::take(&mut page.pending) {
            if let Some(applied) = status::apply_set_beta(&mut page.app, cmd) {
                page.info.last_set_beta = Some(applied);
            }
        }
        page.info.pending = 0;
        page.app.ui(ui);
        page.info.frames += 1;
    }
}

/// The page's clock in seconds, for the frame's time budget and the
/// benchmark (Date.now: whole milliseconds, enough for either).
fn now_s() -> f64 {
    js_sys::Date::now() / 1000.0
}

fn document() -> Option<web_sys::Document> {
    web_sys::window()?.document()
}

/// Shows `text` in the page's `#error` element and hides `#loading`.
fn show_error(text: &str) {
    let Some(doc) = document() else { return };
    if let Some(loading) = doc.get_element_by_id("loading") {
        let _ = loading.set_attribute("hidden", "");
    }
    if let Some(error) = doc.get_element_by_id("error") {
        error.set_text_content(Some(text));
        let _ = error.remove_attribute("hidden");
    }
}

/// Starts the sandbox on the canvas with id `canvas_id`, with the options
/// of the page's URL query. Resolves once the first frame is scheduled;
/// rejects (and shows why on the page) if the canvas or the graphics setup
/// is missing.
#[wasm_bindgen]
pub async fn start(canvas_id: String) -> Result<(), JsValue> {
    let previous = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        show_error(&format!("The simulator crashed: {info}"));
        previous(info);
    }));
    let _ = eframe::WebLogger::init(log::LevelFilter::Info);
    let result = run(&canvas_id).await;
    if let Err(e) = &result {
        let text = e.as_string().unwrap_or_else(|| format!("{e:?}"));
        show_error(&format!("The simulator could not start: {text}"));
    }
    result
}

async fn run(canvas_id: &str) -> Result<(), JsValue> {
    let window = web_sys::window().ok_or("no window")?;
    let search = window.location().search().unwrap_or_default();
    let canvas = document()
        .and_then(|d| d.get_element_by_id(canvas_id))
        .ok_or_else(|| format!("no element #{canvas_id}"))?
        .dyn_into::<web_sys::HtmlCanvasElement>()
        .map_err(|_| format!("#{canvas_id} is not a canvas"))?;
    let options = query::parse(&search);
    let (fetched, fetch_errors) = fetch_checkpoints(&window).await?;
    let mut app = SandboxApp::with_catalogue(options.app.clone(), shipped::catalogue(fetched));
    // The frame's simulation steps stop after the app's time budget, so
    // fast-forward stays smooth.
    app.set_clock(Box::new(now_s));
    for e in options.errors.iter().chain(&fetch_errors) {
        app.show_message(e);
    }
    for e in app.runner().errors() {
        log::warn!("{e}");
    }
    let page = Rc::new(RefCell::new(Page {
        app,
        options: options.app,
        info: PageInfo::default(),
        pending: Vec::new(),
        ctx: None,
    }));
    PAGE.with(|p| *p.borrow_mut() = Some(page.clone()));

    let mut web_options = eframe::WebOptions::default();
    if options.backend == Backend::WebGl
        && let eframe::egui_wgpu::WgpuSetup::CreateNew(setup) = &mut web_options.wgpu_options.wgpu_setup
    {
        setup.instance_descriptor.backends = eframe::wgpu::Backends::GL;
    }
    let runner = eframe::WebRunner::new();
    runner
        .start(
            canvas,
            web_options,
            Box::new(move |cc| {
                {
                    let mut p = page.borrow_mut();
                    p.ctx = Some(cc.egui_ctx.clone());
                    p.info.backend = cc
                        .wgpu_render_state
                        .as_ref()
                        .map(|rs| rs.adapter.get_info().backend.to_str().to_string())
                        .unwrap_or_default();
                }
                Ok(Box::new(WebApp(page)))
            }),
        )
        .await?;
    RUNNER.with(|r| *r.borrow_mut() = Some(runner));
    Ok(())
}

/// Shows `text` in the page's `#loading` element.
fn show_loading(text: &str) {
    if let Some(loading) = document().and_then(|d| d.get_element_by_id("loading")) {
        loading.set_text_content(Some(text));
    }
}

/// Starts fetching `url` (so several requests overlap); [`bytes_of`]
/// awaits the answer.
fn request(window: &web_sys::Window, url: &str) -> (String, wasm_bindgen_futures::JsFuture) {
    (url.to_string(), window.fetch_with_str(url).into())
}

/// The body of a requested file, or why there is none (a network error, an
/// HTTP error status).
async fn bytes_of((url, answer): (String, wasm_bindgen_futures::JsFuture)) -> Result<Vec<u8>, String> {
    let fail = |e: JsValue| {
        format!(
            "cannot fetch {url}: {}",
            e.as_string().unwrap_or_else(|| format!("{e:?}"))
        )
    };
    let response: web_sys::Response = answer.await.map_err(fail)?.dyn_into().map_err(fail)?;
    if !response.ok() {
        return Err(format!(
            "cannot fetch {url}: HTTP {} {}",
            response.status(),
            response.status_text()
        ));
    }
    let body = wasm_bindgen_futures::JsFuture::from(response.array_buffer().map_err(fail)?)
        .await
        .map_err(fail)?;
    Ok(js_sys::Uint8Array::new(&body).to_vec())
}

/// The shipped checkpoints of `checkpoints/index.json`, and why any of them
/// could not be fetched (those are left out, and the viewer says so). No
/// index is an error: the page has no policies.
async fn fetch_checkpoints(window: &web_sys::Window) -> Result<(Vec<Fetched>, Vec<String>), JsValue> {
    show_loading("Loading the policies…");
    let index = bytes_of(request(window, &shipped::url(shipped::INDEX_FILE))).await?;
    let names = shipped::parse_index(&String::from_utf8_lossy(&index))?;
    let requests: Vec<_> = names
        .iter()
        .map(|n| {
            (
                request(window, &shipped::url(&format!("{n}.json"))),
                request(window, &shipped::url(&format!("{n}.safetensors"))),
            )
        })
        .collect();
    let total = names.len();
    let (mut fetched, mut errors) = (Vec::new(), Vec::new());
    for (i, (name, (manifest, weights))) in names.into_iter().zip(requests).enumerate() {
        show_loading(&format!("Loading the policies… {} of {total}", i + 1));
        let got = async { Ok::<_, String>((bytes_of(manifest).await?, bytes_of(weights).await?)) }.await;
        match got {
            Ok((manifest, weights)) => fetched.push(Fetched {
                name,
                manifest: String::from_utf8_lossy(&manifest).into_owned(),
                weights,
            }),
            Err(e) => errors.push(format!("checkpoint {name} left out: {e}")),
        }
    }
    show_loading("Starting the simulator…");
    Ok((fetched, errors))
}

fn with_page<T>(f: impl FnOnce(&mut Page) -> Result<T, String>) -> Result<T, JsError> {
    let page = PAGE
        .with(|p| p.borrow().clone())
        .ok_or_else(|| JsError::new("the simulator has not started"))?;
    let mut page = page
        .try_borrow_mut()
        .map_err(|_| JsError::new("the simulator is busy drawing a frame"))?;
    f(&mut page).map_err(|e| JsError::new(&e))
}

/// The simulator's status as JSON: `frames` drawn, the `backend`, the
/// simulation `step` and `seed`, `playing`, `speed`, the measured `fps` and
/// `steps_per_s`, `episodes` by outcome, the `cars` on the road (`slot`,
/// `beta`, `driver`, `locked`), `message`, `errors`, `compare` and every
/// world of compare mode (`worlds`: `ego`, `step`, `episodes`, `cars`, …),
/// and `pending` and `last_set_beta` for [`tjunction_set_beta`].
#[wasm_bindgen]
pub fn tjunction_status() -> Result<String, JsError> {
    with_page(|p| Ok(status::status_json(&p.app, &p.info)))
}

/// Sets the β of the social car in `slot` (1 to 12) as its slider does, in
/// every world that has the car, applied at the next frame (`last_set_beta` in the status then shows
/// it). Throws for a slot without a car or a β outside −3..3.
#[wasm_bindgen]
pub fn tjunction_set_beta(slot: f64, beta: f64) -> Result<(), JsError> {
    with_page(|p| {
        let cmd = status::set_beta_command(&p.app, slot, beta)?;
        p.pending.push(cmd);
        p.info.pending = p.pending.len();
        if let Some(ctx) = &p.ctx {
            ctx.request_repaint();
        }
        Ok(())
    })
}

/// How fast the simulation alone runs in this browser, without the UI: a
/// fresh runner of the page's scene (its egos side by side, its social
/// drivers, from the fetched checkpoints) and the same scene with its first
/// ego alone, each stepped for `seconds` (`Runner::step_for`; this blocks the
/// page meanwhile). Returns JSON: `compare` and `one_ego`, each with
/// `worlds`, `lockstep_steps_per_s` and `errors`. `web/browser_test.py
/// --measure` prints it beside the frame rates.
#[wasm_bindgen]
pub fn tjunction_bench_simulation(seconds: f64) -> Result<String, JsError> {
    if !(seconds.is_finite() && seconds > 0.0 && seconds <= 60.0) {
        return Err(JsError::new(&format!("seconds must be in (0, 60], got {seconds}")));
    }
    with_page(|p| {
        let egos = p.options.egos();
        let mut rows = serde_json::Map::new();
        for (key, egos) in [("compare", egos.clone()), ("one_ego", egos[..1].to_vec())] {
            let worlds = egos.len();
            let mut r = Runner::with_egos(
                0,
                egos,
                p.options.social.clone(),
                p.options.beta.clone(),
                p.app.catalogue(),
            )?;
            let (steps, took) = r.step_for(seconds, &now_s);
            let rate = steps as f64 / took.max(1e-3);
            let errors: Vec<&str> = r.errors().collect();
            rows.insert(
                key.into(),
                serde_json::json!({"worlds": worlds, "lockstep_steps_per_s": rate, "errors": errors}),
            );
        }
        Ok(serde_json::Value::Object(rows).to_string())
    })
}
