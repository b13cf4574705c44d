//! Trial k's random draws: a generator seeded from (campaign seed, k) alone, so a
//! trial's scenario is the same however the campaign is split over threads or shards.

use toml::Value;

use super::file::{Dist, Numbers, RandomParam};

/// SplitMix64: small, fast, and good enough to seed and draw a few parameters.
#[derive(Debug, Clone)]
pub struct TrialRng(u64);

impl TrialRng {
    /// The generator of trial `k` of a campaign with base seed `seed`.
    pub fn new(seed: u64, k: u64) -> Self {
        let mut r = Self(seed ^ 0x9E37_79B9_7F4A_7C15);
        let _ = r.next_u64();
        Self(r.next_u64() ^ k.wrapping_mul(0xD1B5_4A32_D192_ED03))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// Draws `param` as a TOML value shaped like `base` (the key's value in the base
/// scenario, if set): an array where the base or the distribution has several
/// components, an integer where the base is one or `integer` is set.
pub fn draw(param: &RandomParam, base: Option<&Value>, rng: &mut TrialRng) -> Value {
    if param.dist == Dist::Choice {
        let values = param.values.as_deref().unwrap_or_default();
        let i = ((rng.uniform() * values.len() as f64) as usize).min(values.len() - 1);
        return values[i].clone();
    }
    let base_len = base.and_then(Value::as_array).map(Vec::len);
    let numbers = [&param.low, &param.high, &param.mean, &param.sd]
        .iter()
        .filter_map(|n| n.as_ref().map(Numbers::len))
        .max()
        .unwrap_or(1);
    let len = base_len.unwrap_or(numbers).max(1);
    let integer = param.integer || base.is_some_and(Value::is_integer);
    let component = |k: usize, rng: &mut TrialRng| -> f64 {
        let at = |n: &Option<Numbers>| n.as_ref().and_then(|n| n.at(k));
        let v = match param.dist {
            Dist::Uniform => {
                let (lo, hi) = (
                    at(&param.low).unwrap_or(0.0),
                    at(&param.high).unwrap_or(0.0),
                );
                lo + (hi - lo) * rng.uniform()
            }
            Dist::Normal => {
                at(&param.mean).unwrap_or(0.0) + at(&param.sd).unwrap_or(0.0) * rng.normal()
            }
            Dist::Choice => unreachable!("handled above"),
        };
        let v = at(&param.min).map_or(v, |m| v.max(m));
        at(&param.max).map_or(v, |m| v.min(m))
    };
    let value = |v: f64| {
        if integer {
            Value::Integer(v.round() as i64)
        } else {
            Value::Float(v)
        }
    };
    if base_len.is_some() || len > 1 {
        Value::Array((0..len).map(|k| value(component(k, rng))).collect())
    } else {
        value(component(0, rng))
    }
}

/// A value as a CSV cell: numbers as Rust prints them (round-trip exact), arrays
/// space-separated, strings bare.
pub fn cell_text(value: &Value) -> String {
    match value {
        Value::Float(f) => format!("{f}"),
        Value::Integer(i) => format!("{i}"),
        Value::String(s) => s.clone(),
        Value::Boolean(b) => format!("{b}"),
        Value::Array(a) => a.iter().map(cell_text).collect::<Vec<_>>().join(" "),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_a_function_of_seed_and_trial() {
        let mut a = TrialRng::new(7, 3);
        let mut b = TrialRng::new(7, 3);
        let mut c = TrialRng::new(7, 4);
        let (x, y, z) = (a.next_u64(), b.next_u64(), c.next_u64());
        assert_eq!(x, y);
        assert_ne!(x, z);
        // Uniform in [0, 1) with the right mean; normal with the right spread.
        let mut r = TrialRng::new(1, 0);
        let n = 20_000;
        let mean = (0..n).map(|_| r.uniform()).sum::<f64>() / f64::from(n);
        assert!((mean - 0.5).abs() < 0.01, "{mean}");
        let var = (0..n).map(|_| r.normal().powi(2)).sum::<f64>() / f64::from(n);
        assert!((var - 1.0).abs() < 0.03, "{var}");
    }

    fn param(text: &str) -> RandomParam {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn a_draw_takes_the_shape_of_the_base_value() {
        let mut r = TrialRng::new(1, 0);
        let p = param("key = \"a\"\ndist = \"uniform\"\nlow = 1.0\nhigh = 2.0");
        let base = Value::Array(vec![Value::Float(0.0); 3]);
        let Value::Array(v) = draw(&p, Some(&base), &mut r) else {
            panic!("an array for an array key");
        };
        assert_eq!(v.len(), 3);
        assert!(v
            .iter()
            .all(|x| (1.0..2.0).contains(&x.as_float().unwrap())));
        let int = draw(&p, Some(&Value::Integer(4)), &mut r);
        assert!(matches!(int, Value::Integer(1 | 2)), "{int:?}");
        let clipped =
            param("key = \"a\"\ndist = \"normal\"\nmean = 0.0\nsd = 10.0\nmin = -1.0\nmax = 1.0");
        for _ in 0..100 {
            let v = draw(&clipped, None, &mut r).as_float().unwrap();
            assert!((-1.0..=1.0).contains(&v));
        }
        let choice = param("key = \"a\"\ndist = \"choice\"\nvalues = [2, 3, 4]");
        let mut seen = std::collections::BTreeSet::new();
        for _ in 0..200 {
            seen.insert(draw(&choice, None, &mut r).as_integer().unwrap());
        }
        assert_eq!(seen.into_iter().collect::<Vec<_>>(), vec![2, 3, 4]);
    }
}
