//! The `crossdem` command line: parse, run, print, exit with a documented code
//! (0 success, 1 a check out of tolerance, 2 an error). The subcommands are in `cli/`.

use clap::Parser as _;
use cli::args::{Cli, Command};
use crossdem::Error;
use std::process::ExitCode;

/// Standard output that ends the command quietly (exit 0) when the reader has gone, as
/// `crossdem cases | head -1` does, instead of panicking like `println!`.
macro_rules! out {
    ($($a:tt)*) => {
        {
            use std::io::Write as _;
            write!(std::io::stdout(), $($a)*)
        }
        .map_err(crate::stdout_error)?
    };
}
macro_rules! outln {
    ($($a:tt)*) => {
        {
            use std::io::Write as _;
            writeln!(std::io::stdout(), $($a)*)
        }
        .map_err(crate::stdout_error)?
    };
}
/// Standard error that never panics: a closed stderr loses the message, not the exit code.
macro_rules! errln {
    ($($a:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($a)*);
    }};
}

// After the macros, which the command files use: a macro is in scope from where it is defined.
mod cli;

fn stdout_error(e: std::io::Error) -> Error {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        Error::BrokenPipe
    } else {
        Error::io("(standard output)", e)
    }
}

fn main() -> ExitCode {
    crossdem::lifecycle::install();
    let cli = Cli::parse();
    // A panic is a bug of crossdem's, never an answer to input; should one happen all the same,
    // unwinding runs every guard (engines killed, work directories and partial files removed)
    // and the documented exit code 2 is kept instead of Rust's 101.
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_cli(cli)));
    crossdem::lifecycle::settle();
    let Ok(result) = result else {
        errln!(
            "crossdem: internal error (a bug in crossdem, not in the input): see the panic above"
        );
        return ExitCode::from(2);
    };
    match result {
        Ok(code) => code,
        // The reader of our output has gone (`crossdem cases | head -1`): nothing is wrong.
        Err(Error::BrokenPipe) => ExitCode::SUCCESS,
        Err(e) => {
            let mut shown = e.to_string();
            errln!("crossdem: error: {shown}");
            // Most messages already end with their cause ("out: File exists"): a cause is
            // printed only if it says something the lines above do not.
            let mut src = std::error::Error::source(&e);
            while let Some(s) = src {
                let cause = s.to_string();
                if !shown.contains(&cause) {
                    errln!("  caused by: {cause}");
                    shown.push_str(&cause);
                }
                src = s.source();
            }
            ExitCode::from(2)
        }
    }
}

fn run_cli(cli: Cli) -> Result<ExitCode, Error> {
    match cli.command {
        Command::Cases => cli::scene::cmd_cases(),
        Command::Check(args) => cli::scene::cmd_check(args),
        Command::Run(args) => cli::scene::cmd_run(args),
        Command::Generate(args) => cli::scene::cmd_generate(args),
        Command::Compare(args) => cli::compare::cmd_compare(args),
        Command::Regenerate => cli::verify::cmd_regenerate(),
        Command::Bench(args) => cli::bench::cmd_bench(args),
        Command::Diff(args) => cli::compare::cmd_diff(args),
        Command::Converge(args) => cli::bench::cmd_converge(args),
        Command::Doctor => cli::verify::cmd_doctor(),
        Command::RefreshReferences(args) => cli::verify::cmd_refresh_references(args),
        Command::Verify(args) => cli::verify::cmd_verify(args),
    }
}
