//! Output-time specifications: "START:STOP:COUNT" or "T1,T2,...".

/// Parses a time specification [t_s]; the error names what is wrong.
pub fn parse_times(spec: &str) -> Result<Vec<f64>, String> {
    let bad = |why: &str| format!("invalid `times` = \"{spec}\": {why}");
    let spec_t = spec.trim();
    if spec_t.is_empty() {
        return Err(bad("empty; expected START:STOP:COUNT or T1,T2,..."));
    }
    let number = |s: &str| -> Result<f64, String> {
        let x: f64 = s
            .trim()
            .parse()
            .map_err(|_| bad(&format!("'{}' is not a number", s.trim())))?;
        if !x.is_finite() || x < 0.0 {
            return Err(bad(&format!("{x} must be finite and >= 0 [t_s]")));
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
        Ok((0..n)
            .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
            .collect())
    } else {
        spec_t.split(',').map(number).collect()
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
        assert!(parse_times("nan").unwrap_err().contains("finite"));
    }
}
