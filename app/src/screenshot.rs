//! Headless rendering: the app's frame drawn offscreen with wgpu (lavapipe
//! works; no display needed) through egui_kittest's renderer, saved as a PNG.

use crate::app::SandboxApp;
use anyhow::{Context, Result, anyhow, bail};
use egui_kittest::Harness;
use egui_kittest::wgpu::{WgpuTestRenderer, default_wgpu_setup};
use std::path::Path;

/// Parses `WIDTHxHEIGHT`, for example `1000x600`.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("size `{s}` must look like 1000x600"))?;
    let dim = |v: &str| -> Result<u32, String> {
        match v.trim().parse::<u32>() {
            Ok(n) if (16..=8192).contains(&n) => Ok(n),
            _ => Err(format!("`{v}` in size `{s}` must be a whole number from 16 to 8192")),
        }
    };
    Ok((dim(w)?, dim(h)?))
}

/// A wgpu renderer for offscreen frames, or why none could be made.
pub fn renderer() -> Result<WgpuTestRenderer> {
    let setup = default_wgpu_setup();
    let instance = pollster::block_on(setup.new_instance());
    let config = egui_wgpu::WgpuConfiguration {
        wgpu_setup: setup,
        ..Default::default()
    };
    let state = pollster::block_on(egui_wgpu::RenderState::create(
        &config,
        &instance,
        None,
        egui_wgpu::RendererOptions::PREDICTABLE,
    ))
    .map_err(|e| {
        anyhow!("no usable GPU adapter for offscreen rendering ({e}); on Debian install mesa-vulkan-drivers libvulkan1 and set WGPU_BACKEND=vulkan")
    })?;
    Ok(WgpuTestRenderer::from_render_state(state))
}

/// Renders one frame of `app` at `width`×`height` pixels.
pub fn render(app: SandboxApp, width: u32, height: u32) -> Result<image::RgbaImage> {
    let mut harness = Harness::builder()
        .with_size(egui::vec2(width as f32, height as f32))
        .with_pixels_per_point(1.0)
        .with_render_cursor(false)
        .with_accessibility_check(false)
        .renderer(renderer()?)
        .build_ui_state(|ui, app: &mut SandboxApp| app.ui(ui), app);
    // A few frames so that layout (panel sizes, window positions) settles.
    harness.run_steps(3);
    let img = harness.render().map_err(|e| anyhow!("rendering failed: {e}"))?;
    if img.width() != width || img.height() != height {
        bail!("rendered {}x{} instead of {width}x{height}", img.width(), img.height());
    }
    Ok(img)
}

/// Renders `app` and writes it to `path` as a PNG.
pub fn save_png(app: SandboxApp, width: u32, height: u32, path: &Path) -> Result<()> {
    let img = render(app, width, height)?;
    img.save_with_format(path, image::ImageFormat::Png)
        .with_context(|| format!("writing {}", path.display()))
}
