//! One file per subcommand, each a thin adapter from [`crate::cli`] to the engine; [`dispatch`]
//! is the one `match`.

mod eval;
mod export;
mod import;
mod plot;
mod run;
mod simulate;
mod verify;

use crate::cli::{Command, ImportFormat};

/// A command line that cannot be carried out (exit code 2, as clap's own usage errors).
#[derive(Debug)]
pub struct UsageError(pub String);

impl std::fmt::Display for UsageError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// How a command ended, for `main` to turn into an exit code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Everything done: exit 0.
    Ok,
    /// Done, but something was skipped or looked wrong: exit 3.
    Warnings,
}

pub fn dispatch(command: Command) -> anyhow::Result<Outcome> {
    match command {
        Command::Run(args) => run::run(args),
        Command::Import {
            format: ImportFormat::Lego(args),
        } => import::lego(args),
        Command::Simulate(args) => simulate::simulate(args),
        Command::Eval(args) => eval::eval(args),
        Command::Plot(args) => plot::plot(args),
        Command::Export(args) => export::export(args),
        Command::Verify(args) => verify::verify(args),
    }
}
