//! Value-list specifications: "START:STOP:COUNT" (inclusive, equally spaced) or "V1,V2,...",
//! used for output times and for sweep axes.

/// Most values a range may expand to (the fuzzer found "0:4:614061070" allocating gigabytes).
pub const MAX_COUNT: usize = 100_000;

/// Parses a list of finite numbers for the field `name`; the error names what is wrong.
pub fn parse_values(name: &str, spec: &str) -> Result<Vec<f64>, String> {
    let bad = |why: &str| format!("invalid `{name}` = \"{spec}\": {why}");
    let spec_t = spec.trim();
    if spec_t.is_empty() {
        return Err(bad("empty; expected START:STOP:COUNT or V1,V2,..."));
    }
    let number = |s: &str| -> Result<f64, String> {
        let x: f64 = s
            .trim()
            .parse()
            .map_err(|_| bad(&format!("'{}' is not a number", s.trim())))?;
        if !x.is_finite() {
            return Err(bad(&format!("{x} is not finite")));
        }
        Ok(x)
    };
    if spec_t.contains(':') {
        let parts: Vec<&str> = spec_t.split(':').collect();
        if parts.len() != 3 {
            return Err(bad("expected START:STOP:COUNT"));
        }
        let (a, b) = (number(parts[0])?, number(parts[1])?);
        let n: usize = parts[2].trim().parse().map_err(|_| {
            bad(&format!(
                "COUNT '{}' is not a whole number",
                parts[2].trim()
            ))
        })?;
        if b <= a {
            return Err(bad(
                "STOP must be greater than START (empty or reversed range)",
            ));
        }
        if n < 2 {
            return Err(bad("COUNT must be >= 2"));
        }
        if n > MAX_COUNT {
            return Err(bad(&format!("COUNT must be <= {MAX_COUNT}")));
        }
        Ok((0..n)
            .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
            .collect())
    } else {
        spec_t.split(',').map(number).collect()
    }
}

/// Parses output times \[t_s\]: a value list whose entries are all >= 0.
pub fn parse_times(spec: &str) -> Result<Vec<f64>, String> {
    let times = parse_values("times", spec)?;
    match times.iter().find(|&&t| t < 0.0) {
        Some(t) => Err(format!(
            "invalid `times` = \"{spec}\": {t} must be finite and >= 0 [t_s]"
        )),
        None => Ok(times),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_and_lists() {
        assert_eq!(
            parse_times("0:1:5").unwrap(),
            vec![0.0, 0.25, 0.5, 0.75, 1.0]
        );
        assert_eq!(parse_times("0.3, 0.6").unwrap(), vec![0.3, 0.6]);
        assert!(parse_times("2:1:5").unwrap_err().contains("reversed"));
        assert!(parse_times("0:1:1")
            .unwrap_err()
            .contains("COUNT must be >= 2"));
        assert!(parse_times("").unwrap_err().contains("empty"));
        assert!(parse_times("0,x")
            .unwrap_err()
            .contains("'x' is not a number"));
        assert!(parse_times("-1")
            .unwrap_err()
            .contains("must be finite and >= 0"));
        assert!(parse_times("nan").unwrap_err().contains("not finite"));
        assert_eq!(parse_values("u", "-1,2").unwrap(), vec![-1.0, 2.0]);
        assert!(parse_values("phi0", "0.1:0.5")
            .unwrap_err()
            .starts_with("invalid `phi0`"));
    }
}
