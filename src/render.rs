//! Top-down pictures of one factory: partition cells, every kind of entity in its own
//! colour, carried bricks, and a heads-up line with the step and the bricks delivered.

use crate::choice::Choice;
use crate::sim::consts::*;
use crate::sim::geometry::machine_box;
use crate::sim::layout::Vec2i;
use crate::sim::rules::assign_partitions::cell_polygon;
use crate::sim::scenario::Scenario;
use crate::sim::state::World;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::sync::Once;

/// Which part of the floor a picture shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum View {
    /// The working area: trucks, stock and spawn points with a margin.
    #[default]
    Work,
    /// The whole floor.
    Full,
}

impl Choice for View {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (View::Work, "work", "The working area: trucks, stock and spawn points with a margin"),
        (View::Full, "full", "The whole floor"),
    ];
}

const BACKGROUND: RGBColor = RGBColor(236, 236, 230);
const OBSTACLE: RGBColor = RGBColor(90, 90, 96);
const HEAVY: RGBColor = RGBColor(130, 86, 50);
const TRUCK: RGBColor = RGBColor(40, 90, 170);
const ZONE: RGBColor = RGBColor(150, 190, 240);
const MACHINE: RGBColor = RGBColor(240, 140, 20);
const HUMAN: RGBColor = RGBColor(200, 40, 160);
const BRICK: RGBColor = RGBColor(190, 40, 30);
const LIFTER: RGBColor = RGBColor(250, 200, 30);
const FAILED: RGBColor = RGBColor(40, 40, 40);

/// Distinct pale colours for partition cells.
fn cell_colour(i: usize) -> RGBColor {
    let hue = (i as f64 * 0.618_034).fract();
    let hsl = HSLColor(hue, 0.55, 0.82);
    let (r, g, b) = hsl.rgb();
    RGBColor(r, g, b)
}

pub(crate) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font ships inside the `dejavu` crate, so no system fonts are needed.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

/// The floor rectangle (x0, y0, x1, y1) that a view shows, in cm.
pub fn view_bounds(s: &Scenario, view: View) -> (i32, i32, i32, i32) {
    let p = &s.params;
    if view == View::Full {
        return (0, 0, p.floor_w, p.floor_h);
    }
    let mut pts: Vec<Vec2i> = s.spawns.iter().chain(s.stock.iter()).copied().collect();
    for t in &s.trucks {
        pts.push(Vec2i { x: t.x0, y: t.y0 });
        pts.push(Vec2i { x: t.x1, y: t.zone_y1.max(t.y1) });
    }
    let margin = 800;
    let x0 = pts.iter().map(|v| v.x).min().unwrap_or(0) - margin;
    let y0 = pts.iter().map(|v| v.y).min().unwrap_or(0) - margin;
    let x1 = pts.iter().map(|v| v.x).max().unwrap_or(p.floor_w) + margin;
    let y1 = pts.iter().map(|v| v.y).max().unwrap_or(p.floor_h) + margin;
    (x0.max(0), y0.max(0), x1.min(p.floor_w), y1.min(p.floor_h))
}

/// Pixel size of a picture of `bounds`, `width` pixels wide.
pub fn picture_size(bounds: (i32, i32, i32, i32), width: u32) -> (u32, u32) {
    let (x0, y0, x1, y1) = bounds;
    let h = (width as f64 * (y1 - y0) as f64 / (x1 - x0) as f64).round() as u32;
    (width, h.max(64) + HUD_HEIGHT)
}

const HUD_HEIGHT: u32 = 28;

/// Draws factory `f` of `w` onto `area`, with a heads-up line. One function of ~90 lines
/// on purpose: it reads top to bottom in drawing order (cells, solids, movers, bricks,
/// lifters, text), every layer using the same pixel-mapping closures.
pub fn draw_factory<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &Scenario,
    w: &World,
    f: usize,
    bounds: (i32, i32, i32, i32),
    title: &str,
) -> anyhow::Result<()> {
    register_font();
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow::anyhow!("drawing failed: {e}");
    area.fill(&WHITE).map_err(err)?;
    let (width, height) = area.dim_in_pixel();
    let (hud, floor) = area.split_vertically(HUD_HEIGHT);
    let (bx0, by0, bx1, _) = bounds;
    let scale = width as f64 / (bx1 - bx0) as f64;
    let px = |x: i32, y: i32| -> (i32, i32) {
        (
            ((x - bx0) as f64 * scale).round() as i32,
            (height as f64 - HUD_HEIGHT as f64 - (y - by0) as f64 * scale).round() as i32,
        )
    };
    let radius = |r: i32| ((r as f64 * scale).round() as i32).max(2);
    let rect = |x0: i32, y0: i32, x1: i32, y1: i32, c: RGBColor, filled: bool| {
        let style = if filled { c.filled() } else { c.stroke_width(1) };
        Rectangle::new([px(x0, y1), px(x1, y0)], style)
    };
    floor.fill(&BACKGROUND).map_err(err)?;

    let one = w.factory(f);
    let n = w.dims.lifters;
    let (pos, health, cargo) = (one.pos, one.health, one.cargo);
    for i in 0..n {
        let poly = cell_polygon(&s.params, pos, health, i);
        if poly.len() >= 3 {
            let pts: Vec<(i32, i32)> = poly.iter().map(|v| px(v[0].round() as i32, v[1].round() as i32)).collect();
            floor.draw(&Polygon::new(pts.clone(), cell_colour(i).filled())).map_err(err)?;
            let mut outline = pts;
            outline.push(outline[0]);
            floor.draw(&PathElement::new(outline, RGBColor(120, 120, 120).stroke_width(1))).map_err(err)?;
        }
    }
    for t in &s.trucks {
        floor.draw(&rect(t.zone_x0, t.zone_y0, t.zone_x1, t.zone_y1, ZONE, true)).map_err(err)?;
        floor.draw(&rect(t.x0, t.y0, t.x1, t.y1, TRUCK, true)).map_err(err)?;
    }
    for b in &s.boxes {
        let c = if b.kind == BOX_HEAVY_MACHINE { HEAVY } else { OBSTACLE };
        floor.draw(&rect(b.x0, b.y0, b.x1, b.y1, c, true)).map_err(err)?;
    }
    for (path, sh) in s.machines.iter().zip(one.shuttle) {
        let (x0, y0, x1, y1) = machine_box(path, sh.offset);
        floor.draw(&rect(x0, y0, x1, y1, MACHINE, true)).map_err(err)?;
    }
    let hb = s.params.brick_half;
    for b in one.bricks {
        if b.holder == BRICK_ON_FLOOR {
            floor.draw(&rect(b.x - hb, b.y - hb, b.x + hb, b.y + hb, BRICK, true)).map_err(err)?;
        }
    }
    for &h in one.human_pos {
        floor.draw(&Circle::new(px(h.x, h.y), radius(s.params.human_radius), HUMAN.filled())).map_err(err)?;
    }
    let label = ("sans-serif", (radius(s.params.lifter_radius) as f64 * 1.2).clamp(9.0, 18.0)).into_font();
    for i in 0..n {
        let c = px(pos[i].x, pos[i].y);
        let r = radius(s.params.lifter_radius);
        let colour = if health[i].active != 0 { LIFTER } else { FAILED };
        floor.draw(&Circle::new(c, r, colour.filled())).map_err(err)?;
        floor.draw(&Circle::new(c, r, BLACK.stroke_width(1))).map_err(err)?;
        if cargo[i] != NONE {
            let b = (r / 2).max(2);
            floor.draw(&Rectangle::new([(c.0 - b, c.1 - b), (c.0 + b, c.1 + b)], BRICK.filled())).map_err(err)?;
        }
        if r >= 6 {
            floor.draw(&Text::new(format!("{i}"), (c.0 + r, c.1 - r - 4), label.clone())).map_err(err)?;
        }
    }
    let (clock, st) = (one.clock, one.stats);
    let line = format!(
        "{title}  step {}  episode {}  delivered {}  collections {}  active {}/{}",
        clock.step,
        clock.episode,
        st.delivered,
        st.collections,
        health.iter().filter(|h| h.active != 0).count(),
        n
    );
    hud.draw(&Text::new(line, (8, 6), ("sans-serif", 15).into_font().color(&BLACK))).map_err(err)?;
    Ok(())
}

/// Writes a PNG of factory 0.
pub fn write_png(
    path: &std::path::Path,
    s: &Scenario,
    w: &World,
    view: View,
    width: u32,
    title: &str,
) -> anyhow::Result<()> {
    let bounds = view_bounds(s, view);
    let size = picture_size(bounds, width);
    let area = BitMapBackend::new(path, size).into_drawing_area();
    draw_factory(&area, s, w, 0, bounds, title)?;
    area.present().map_err(|e| anyhow::anyhow!("cannot write {}: {e}", path.display()))
}

/// A picture of factory `f` in memory: (width, height, RGB bytes row by row).
pub fn rgb(
    s: &Scenario,
    w: &World,
    f: usize,
    view: View,
    width: u32,
    title: &str,
) -> anyhow::Result<(u32, u32, Vec<u8>)> {
    anyhow::ensure!(f < w.dims.factories, "factory {f} does not exist: there are {}", w.dims.factories);
    anyhow::ensure!((64..=8192).contains(&width), "a picture must be 64 to 8192 pixels wide, not {width}");
    let bounds = view_bounds(s, view);
    let (pw, ph) = picture_size(bounds, width);
    let mut pixels = vec![0u8; pw as usize * ph as usize * 3];
    {
        let area = BitMapBackend::with_buffer(&mut pixels, (pw, ph)).into_drawing_area();
        draw_factory(&area, s, w, f, bounds, title)?;
        area.present().map_err(|e| anyhow::anyhow!("drawing failed: {e}"))?;
    }
    Ok((pw, ph, pixels))
}

/// An animated GIF of factory 0, one frame per call of [`GifWriter::frame`].
pub struct GifWriter<'a> {
    area: DrawingArea<BitMapBackend<'a>, Shift>,
    bounds: (i32, i32, i32, i32),
    path: std::path::PathBuf,
}

impl<'a> GifWriter<'a> {
    pub fn create(
        path: &'a std::path::Path,
        s: &Scenario,
        view: View,
        width: u32,
        frame_ms: u32,
    ) -> anyhow::Result<Self> {
        let bounds = view_bounds(s, view);
        let size = picture_size(bounds, width);
        let backend = BitMapBackend::gif(path, size, frame_ms)
            .map_err(|e| anyhow::anyhow!("cannot create {}: {e}", path.display()))?;
        Ok(GifWriter { area: backend.into_drawing_area(), bounds, path: path.to_path_buf() })
    }
    pub fn frame(&mut self, s: &Scenario, w: &World, title: &str) -> anyhow::Result<()> {
        draw_factory(&self.area, s, w, 0, self.bounds, title)?;
        self.area.present().map_err(|e| anyhow::anyhow!("cannot write {}: {e}", self.path.display()))
    }
}
