//! The `verisph` command line.

use clap::{Parser, Subcommand};
use std::io::Write;
use std::process::ExitCode;
use verisph::verify;

#[derive(Parser)]
#[command(
    name = "verisph",
    version,
    about = "A verification-first SPH research toolkit"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the verification cases of verification/*.toml and print a table (or JSON).
    Verify {
        /// Print one JSON document instead of the table.
        #[arg(long)]
        json: bool,
        /// Run the full-resolution versions of the cases that have one.
        #[arg(long)]
        full: bool,
        /// List the cases (name, check, quantity) without running them.
        #[arg(long)]
        list: bool,
        /// Run only the cases whose name contains one of these strings.
        names: Vec<String>,
    },
    /// List the kernels and their support radii.
    Kernels,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Verify {
            json,
            full,
            list,
            names,
        } => run_verify(json, full, list, &names),
        Command::Kernels => {
            for k in verisph::kernel::KernelName::ALL {
                println!("{:<16} support {}h", k.as_str(), k.support());
            }
            ExitCode::SUCCESS
        }
    }
}

fn run_verify(json: bool, full: bool, list: bool, names: &[String]) -> ExitCode {
    let cases = match verify::all_cases().and_then(|c| verify::select(c, names)) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("verisph verify: {e}");
            return ExitCode::from(2);
        }
    };
    if list {
        for c in &cases {
            println!("{:<58} {:<34} {}", c.name, c.spec.check, c.spec.quantity);
        }
        return ExitCode::SUCCESS;
    }
    let start = std::time::Instant::now();
    let report = if json {
        verify::run_cases(&cases, full, |_| {})
    } else {
        println!("{}", verify::table_header());
        verify::run_cases(&cases, full, |r| {
            println!("{}", verify::format_row(r));
            let _ = std::io::stdout().flush();
        })
    };
    if json {
        match serde_json::to_string_pretty(&report) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("verisph verify: cannot serialise the report: {e}");
                return ExitCode::from(2);
            }
        }
    } else {
        println!(
            "\n{} passed, {} failed ({} cases, {:.1} s{})",
            report.passed,
            report.failed,
            report.cases.len(),
            start.elapsed().as_secs_f64(),
            if full { ", full resolution" } else { "" }
        );
    }
    if report.failed == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}
