//! The `tourlabel` binary: parse arguments, set up logging, run a subcommand or open the app.

use std::process::ExitCode;

use clap::Parser;

mod cli;

use cli::Cli;

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let args = Cli::parse();
    let result = match &args.command {
        Some(command) => cli::run(command),
        None => open_app(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", cli::error_chain(&e));
            ExitCode::FAILURE
        }
    }
}

#[cfg(feature = "gui")]
fn open_app() -> anyhow::Result<()> {
    tourlabel::ui::run_app(Vec::new())
}

#[cfg(not(feature = "gui"))]
fn open_app() -> anyhow::Result<()> {
    use clap::CommandFactory;
    Cli::command().print_help()?;
    println!("\n(built without the `gui` feature: no app to open)");
    Ok(())
}
