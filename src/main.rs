// ---- daemon helper wiring: `watch` and `submit` only (lead reconciles at merge) ----
use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(name = "pixtween", version, about = "Keyframe animation for pixel art")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run the folder-watch daemon.
    Watch(pixtween::cli::watch::WatchArgs),
    /// Submit a job to a daemon's folder.
    Submit(pixtween::cli::submit::SubmitArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let res = match cli.command {
        Command::Watch(a) => pixtween::cli::watch::run(a),
        Command::Submit(a) => pixtween::cli::submit::run(a),
    };
    match res {
        Ok(code) => std::process::ExitCode::from(code.clamp(0, 255) as u8),
        Err(e) => {
            eprintln!("pixtween: {e}");
            std::process::ExitCode::from(1)
        }
    }
}
// ---- end daemon helper wiring ----
