//! The values of flags that more than one subcommand takes, each parsed from its text with a
//! message that says what was expected: `--seeds A..B` ([`SeedRange`]), `--pointmap-size WxH`
//! ([`PixelSize`]), `--mode fast|reference` ([`Mode`]).

use std::fmt;
use std::ops::Range;
use std::str::FromStr;

use clap::ValueEnum;

/// Why a flag's value did not parse (clap prints it as a usage error).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArgValueError(String);

impl fmt::Display for ArgValueError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ArgValueError {}

impl ArgValueError {
    /// An error saying `why`.
    pub fn new(why: impl Into<String>) -> Self {
        Self(why.into())
    }
}

/// A half-open range of seeds `A..B` with A < B.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SeedRange(pub Range<u64>);

impl FromStr for SeedRange {
    type Err = ArgValueError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |why: &str| {
            ArgValueError(format!(
                "{why}: expected A..B with integers 0 <= A < B (half-open, e.g. 0..10)"
            ))
        };
        let (a, b) = s
            .split_once("..")
            .ok_or_else(|| err(&format!("'{s}' has no '..'")))?;
        if b.starts_with('=') {
            return Err(err("inclusive ranges (A..=B) are not accepted"));
        }
        let parse = |part: &str, which: &str| {
            part.trim().parse::<u64>().map_err(|_| {
                err(&format!(
                    "{which} bound '{part}' is not a non-negative integer"
                ))
            })
        };
        let (a, b) = (parse(a, "lower")?, parse(b, "upper")?);
        if a >= b {
            return Err(err(&format!("'{s}' is empty")));
        }
        Ok(SeedRange(a..b))
    }
}

impl SeedRange {
    /// The first seed, A.
    pub fn first(&self) -> u64 {
        self.0.start
    }
}

/// An image size `WxH` in pixels, both positive.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PixelSize(pub u32, pub u32);

impl FromStr for PixelSize {
    type Err = ArgValueError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = || {
            ArgValueError(format!(
                "'{s}': expected WxH with positive integers, e.g. 128x72"
            ))
        };
        let (w, h) = s.split_once('x').ok_or_else(err)?;
        let w: u32 = w.trim().parse().map_err(|_| err())?;
        let h: u32 = h.trim().parse().map_err(|_| err())?;
        if w == 0 || h == 0 {
            return Err(err());
        }
        Ok(PixelSize(w, h))
    }
}

/// Solver mode of `hsfm replay` and of `hsfm bench calibrate`'s M2 row (DESIGN §5.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Mode {
    /// Structured Gauss–Newton / LM solver.
    Fast,
    /// The release's Adam schedule, the baseline.
    Reference,
}

impl From<Mode> for hsfm::solver::SolverMode {
    fn from(mode: Mode) -> Self {
        match mode {
            Mode::Fast => hsfm::solver::SolverMode::Fast,
            Mode::Reference => hsfm::solver::SolverMode::Reference,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_ranges_parse() {
        assert_eq!("0..10".parse::<SeedRange>(), Ok(SeedRange(0..10)));
        assert_eq!("3..4".parse::<SeedRange>(), Ok(SeedRange(3..4)));
        for bad in [
            "", "5", "..3", "3..", "a..b", "-1..3", "4..4", "5..2", "1..=3", "1...3",
        ] {
            let err = bad.parse::<SeedRange>().expect_err(bad);
            assert!(err.to_string().contains("expected A..B"), "{bad}: {err}");
        }
    }

    #[test]
    fn pixel_sizes_parse() {
        assert_eq!("128x72".parse::<PixelSize>(), Ok(PixelSize(128, 72)));
        for bad in ["", "64", "0x72", "128x0", "ax72", "128X72"] {
            let err = bad.parse::<PixelSize>().expect_err(bad);
            assert!(err.to_string().contains("expected WxH"), "{bad}: {err}");
        }
    }
}
