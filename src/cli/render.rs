//! `lifters render`: a PNG of a factory after some steps, or an animated GIF of them.

use crate::cli::choice::choice;
use lifters::env::{decisions_in, make_env, rollout};
use lifters::render::{GifWriter, View, write_png};
use lifters::sim::scenario;
use std::path::PathBuf;

#[derive(clap::Args, Debug, Clone)]
pub struct RenderArgs {
    #[command(flatten)]
    pub run: super::RunArgs,
    /// Steps to run before the picture (PNG), or the length of the animation (GIF).
    #[arg(long, default_value_t = 600)]
    pub steps: u32,
    /// Output file: .png for one picture, .gif for an animation.
    #[arg(long)]
    pub out: PathBuf,
    /// Which part of the floor to show.
    #[arg(long, value_parser = choice::<View>(), default_value = "work")]
    pub view: View,
    /// Picture width in pixels.
    #[arg(long, default_value_t = 1000)]
    pub width: u32,
    /// GIF only: steps between frames.
    #[arg(long, default_value_t = 10)]
    pub every: u32,
}

pub fn run(a: RenderArgs) -> anyhow::Result<()> {
    let ext = a.out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let gif = match ext.as_deref() {
        Some("png") => false,
        Some("gif") => true,
        _ => anyhow::bail!("--out {} must end in .png or .gif", a.out.display()),
    };
    anyhow::ensure!((200..=4000).contains(&a.width), "--width {} is outside 200..=4000", a.width);
    anyhow::ensure!(a.every >= 1, "--every must be at least 1");
    let run = &a.run;
    let chosen = run.who.choose(run.backend)?;
    let s = scenario::load(&chosen.scenario, run.seed)?;
    let mut actor = chosen.actor_choice(&s)?.make(&s, 1, run.seed);
    let decisions = decisions_in(&s, a.steps, "--steps")?;
    let frame_every = decisions_in(&s, a.every, "--every")?;
    let mut env = make_env(&s, 1, run.backend)?;
    let title = format!("{} · {} · seed {}", chosen.scenario, chosen.label, run.seed);
    let bar = lifters::env::progress_bar(decisions as u64, "rendering");
    if gif {
        let mut writer = GifWriter::create(&a.out, &s, a.view, a.width, 100 * a.every.min(10))?;
        writer.frame(&s, env.world()?, &title)?;
        rollout(env.as_mut(), actor.as_mut(), decisions, |step| {
            bar.set_position(step.t as u64 + 1);
            if (step.t + 1) % frame_every == 0 { writer.frame(&s, step.env.world()?, &title) } else { Ok(()) }
        })?;
    } else {
        rollout(env.as_mut(), actor.as_mut(), decisions, |step| {
            bar.set_position(step.t as u64 + 1);
            Ok(())
        })?;
        write_png(&a.out, &s, env.world()?, a.view, a.width, &title)?;
    }
    bar.finish_and_clear();
    eprintln!("wrote {}", a.out.display());
    Ok(())
}
