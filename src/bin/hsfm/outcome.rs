//! How a subcommand ends: [`Outcome`] when it ran to its end, [`Error`] when it failed, and
//! [`print_report`], the one way a report reaches stdout (a table, or one JSON object with
//! `--json`). `main` turns each into its exit code.

use std::fmt;

/// How a subcommand ended, short of an error.
#[derive(Debug)]
pub enum Outcome {
    /// It did its job.
    Done,
    /// It did its job, but its input was not clean (exit code 4).
    InputNotClean {
        /// The subcommand, e.g. `replay`.
        command: &'static str,
        /// What was wrong with the input, in one line.
        problems: String,
    },
    /// It does not offer what was asked: nothing was done (exit code 3).
    NotOffered {
        /// The subcommand as typed, e.g. `node`.
        command: String,
        /// Why, and what to use instead.
        why: String,
    },
}

/// The error of a subcommand that ran and failed; becomes exit code 1.
pub type Error = Box<dyn std::error::Error + Send + Sync>;

/// Prints a report as one JSON object, or as its aligned table.
pub fn print_report<R: serde::Serialize + fmt::Display>(
    report: &R,
    json: bool,
) -> Result<(), Error> {
    if json {
        println!("{}", serde_json::to_string(report)?);
    } else {
        print!("{report}");
    }
    Ok(())
}
