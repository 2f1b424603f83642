//! The value parsers of numeric flags: one rule per kind of number, so that
//! a flag refuses `nan`, `inf`, `1e309`, `0` or a negative number in the
//! same words whether it is given as `--x=v` or `--x v` (every numeric flag
//! also takes `allow_hyphen_values`, so that clap hands `-1`, `-inf` or
//! `-0.01,0.005` to its parser instead of reading it as a flag). clap
//! reports a refusal as `--x v: what is allowed` ([`super::clap_refusal`]).

/// A number as the scene files write them (`0.5`, `1e-3`, `2pi`); `what`
/// names what it must be, for the refusal of a text that is no number.
fn number(s: &str, what: &str) -> Result<f64, String> {
    ibrod::scene::parse_number_text(s).ok_or_else(|| format!("not a number; {what}"))
}

/// A positive, finite number (a viscosity, a time, a width).
pub fn positive(s: &str) -> Result<f64, String> {
    const WHAT: &str = "must be a positive, finite number";
    match number(s, WHAT)? {
        v if v > 0.0 && v.is_finite() => Ok(v),
        _ => Err(WHAT.into()),
    }
}

/// A positive, finite number of seconds (an end time, an interval).
pub fn seconds(s: &str) -> Result<f64, String> {
    const WHAT: &str = "must be a positive, finite number of seconds";
    match number(s, WHAT)? {
        v if v > 0.0 && v.is_finite() => Ok(v),
        _ => Err(WHAT.into()),
    }
}

/// A finite number of seconds at or after the start (a time to look at).
pub fn time(s: &str) -> Result<f64, String> {
    const WHAT: &str = "must be a finite time >= 0 s";
    match number(s, WHAT)? {
        v if v >= 0.0 && v.is_finite() => Ok(v),
        _ => Err(WHAT.into()),
    }
}

/// A finite number >= 0 (an intrinsic curvature, a threshold).
pub fn non_negative(s: &str) -> Result<f64, String> {
    const WHAT: &str = "must be a finite number >= 0";
    match number(s, WHAT)? {
        v if v >= 0.0 && v.is_finite() => Ok(v),
        _ => Err(WHAT.into()),
    }
}

/// Any finite number (an angle in degrees).
pub fn finite(s: &str) -> Result<f64, String> {
    const WHAT: &str = "must be a finite number";
    match number(s, WHAT)? {
        v if v.is_finite() => Ok(v),
        _ => Err(WHAT.into()),
    }
}

fn whole(s: &str, lo: u64, what: &str) -> Result<u64, String> {
    match s.trim().parse::<u64>() {
        Ok(v) if v >= lo => Ok(v),
        _ => Err(what.into()),
    }
}

/// A whole number >= 1 (a count of steps, threads, points, frames).
pub fn count(s: &str) -> Result<usize, String> {
    whole(s, 1, "must be a whole number >= 1").and_then(fits)
}

/// The most worker threads a flag asks for.
pub const MAX_THREADS: usize = 1024;

/// A number of worker threads, 1 to [`MAX_THREADS`].
pub fn threads(s: &str) -> Result<usize, String> {
    const WHAT: &str = "must be a whole number of threads from 1 to 1024";
    match count(s) {
        Ok(n) if n <= MAX_THREADS => Ok(n),
        _ => Err(WHAT.into()),
    }
}

/// [`count`] as a `u64` (a step count).
pub fn count_u64(s: &str) -> Result<u64, String> {
    whole(s, 1, "must be a whole number >= 1")
}

/// A whole number >= 0 (an index: a step, a point).
pub fn index(s: &str) -> Result<usize, String> {
    whole(s, 0, "must be a whole number >= 0").and_then(fits)
}

/// [`index`] as a `u64` (a step number).
pub fn index_u64(s: &str) -> Result<u64, String> {
    whole(s, 0, "must be a whole number >= 0")
}

/// A whole number of pixels >= 1 (a picture's side; its range is the
/// renderer's).
pub fn pixels(s: &str) -> Result<u32, String> {
    whole(s, 1, "must be a whole number of pixels >= 1")
        .and_then(|v| u32::try_from(v).map_err(|_| "is too large".to_string()))
}

fn fits(v: u64) -> Result<usize, String> {
    usize::try_from(v).map_err(|_| "is too large".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_refuses_what_is_no_value_of_it() {
        for bad in ["nan", "NaN", "inf", "-inf", "1e309", "-1e309", "x", ""] {
            assert!(positive(bad).is_err(), "{bad}");
            assert!(seconds(bad).is_err(), "{bad}");
            assert!(time(bad).is_err(), "{bad}");
            assert!(non_negative(bad).is_err(), "{bad}");
            assert!(finite(bad).is_err(), "{bad}");
            assert!(count(bad).is_err(), "{bad}");
            assert!(index(bad).is_err(), "{bad}");
        }
        for zero_or_less in ["0", "-0", "-1", "-1e-300"] {
            assert!(positive(zero_or_less).is_err());
            assert!(seconds(zero_or_less).is_err());
            assert!(count(zero_or_less).is_err());
        }
        for negative in ["-1", "-1e-300", "-2pi"] {
            assert!(non_negative(negative).is_err());
            assert!(time(negative).is_err());
            assert!(index(negative).is_err());
        }
        assert_eq!(positive("2pi"), Ok(2.0 * std::f64::consts::PI));
        assert_eq!(seconds("1e-3"), Ok(1e-3));
        assert_eq!(time("0"), Ok(0.0));
        assert_eq!(non_negative("0"), Ok(0.0));
        assert_eq!(finite("-30"), Ok(-30.0));
        assert_eq!(count("3"), Ok(3));
        assert_eq!(index("0"), Ok(0));
        assert_eq!(threads("2"), Ok(2));
        assert!(threads("1025").is_err() && threads("0").is_err());
        assert!(count("1.5").is_err() && count("1e3").is_err());
        assert_eq!(
            seconds("nan").unwrap_err(),
            "must be a positive, finite number of seconds"
        );
    }
}
