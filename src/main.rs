//! The `ibrod` command line: parse and dispatch (`src/cli/`); no physics here.

mod cli;

fn main() -> std::process::ExitCode {
    cli::main()
}
