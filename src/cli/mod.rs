//! The command line: `pixtween demo | tween | inspect | bench | watch |
//! submit | aseprite | compare | quality | package-extension`.
//!
//! A thin layer, like ripgrep's: parse arguments with clap, call the
//! library, print a clear error and return a non-zero exit code on failure.

/// `print!` for the commands' stdout. A closed pipe (`pixtween bench |
/// head`) ends the process quietly with exit code 0 instead of a panic, as
/// ripgrep does; other write errors are ignored, as a terminal would.
macro_rules! out {
    ($($t:tt)*) => { $crate::cli::write_out(format_args!($($t)*)) };
}

/// `println!` through [`out!`].
macro_rules! outln {
    ($($t:tt)*) => { $crate::cli::write_out(format_args!("{}\n", format_args!($($t)*))) };
}

pub mod aseprite;
mod bench;
pub mod compare;
mod demo;
mod inspect;
pub mod package;
pub mod progress;
pub mod quality;
pub mod selout;
pub mod submit;
mod tween;
pub mod watch;

use clap::{Parser, Subcommand};

/// Keyframe animation for pixel art that keeps outlines clean.
#[derive(Debug, Parser)]
#[command(name = "pixtween", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Tween the sprite embedded in the binary into ./pixtween-demo/.
    Demo(demo::DemoArgs),
    /// Run a `pixtween/1` request: frames, result.json and preview.gif.
    Tween(tween::TweenArgs),
    /// Draw a sprite's feature lines, junctions and mesh, and summarize them.
    Inspect(inspect::InspectArgs),
    /// Time preprocessing and tweens on generated sprites.
    Bench(bench::BenchArgs),
    /// Run the folder-watch daemon on a job folder (ROOT).
    Watch(watch::WatchArgs),
    /// Submit a job folder or request to a daemon's ROOT (the reference client).
    Submit(submit::SubmitArgs),
    /// Tween an .aseprite file through Aseprite in batch mode (starts a daemon if none runs).
    Aseprite(aseprite::AsepriteArgs),
    /// Write the Aseprite extension `pixtween.aseprite-extension` into a folder.
    PackageExtension(package::PackageArgs),
    /// Run one request with every method and draw them side by side.
    Compare(compare::CompareArgs),
    /// Measure line artefacts of every method on a folder of sprites.
    Quality(quality::QualityArgs),
}

/// Runs the command line and returns the process exit code.
pub fn main() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return code;
        }
    };
    let result = match cli.command {
        Command::Demo(a) => demo::run(&a),
        Command::Tween(a) => tween::run(&a),
        Command::Inspect(a) => inspect::run(&a),
        Command::Bench(a) => bench::run(&a),
        Command::PackageExtension(a) => package::run(a),
        Command::Aseprite(a) => aseprite::run(a),
        Command::Watch(a) => watch::run(a),
        Command::Submit(a) => submit::run(a),
        Command::Compare(a) => compare::run(&a),
        Command::Quality(a) => quality::run(&a),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("pixtween: error: {e}");
            1
        }
    }
}

/// Writes to stdout for [`out!`] / [`outln!`].
pub(crate) fn write_out(args: std::fmt::Arguments<'_>) {
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    if let Err(e) = stdout.write_fmt(args).and_then(|()| stdout.flush())
        && e.kind() == std::io::ErrorKind::BrokenPipe
    {
        std::process::exit(0);
    }
}
