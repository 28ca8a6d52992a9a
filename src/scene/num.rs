//! Scalar syntax with Java's rules (`Integer.parseInt`, `Float.parseFloat`,
//! `Boolean.valueOf`), on token bytes.

/// `Integer.parseInt`: optional sign, decimal digits, must fit in i32.
#[inline]
pub fn parse_i32(b: &[u8]) -> Option<i32> {
    let (neg, digits) = match b.first()? {
        b'-' => (true, &b[1..]),
        b'+' => (false, &b[1..]),
        _ => (false, b),
    };
    if digits.is_empty() {
        return None;
    }
    let mut v: i64 = 0;
    for &c in digits {
        let d = c.wrapping_sub(b'0');
        if d > 9 {
            return None;
        }
        v = v * 10 + d as i64;
        if v > 1 << 31 {
            return None;
        }
    }
    let v = if neg { -v } else { v };
    i32::try_from(v).ok()
}

/// `Float.parseFloat`: optional sign; decimal (`1`, `1.`, `.5`, `1e-3`) or
/// hexadecimal (`0x1.8p3`) significand; optional `f`/`F`/`d`/`D` suffix;
/// `NaN` and `Infinity`; surrounding whitespace (quoted tokens) ignored.
/// Rust-only spellings such as `inf` and `nan` are rejected.
#[inline]
pub fn parse_f32(b: &[u8]) -> Option<f32> {
    // Fast path: a plain decimal number, the common case in big meshes.
    let first = *b.first()?;
    let lead = if first == b'-' || first == b'+' {
        b.get(1).copied()?
    } else {
        first
    };
    if lead.is_ascii_digit() || lead == b'.' {
        if let Ok((v, n)) = fast_float2::parse_partial::<f32, _>(b) {
            if n == b.len() {
                return Some(v);
            }
        }
    }
    parse_f32_slow(b)
}

fn parse_f32_slow(b: &[u8]) -> Option<f32> {
    // Java's String.trim removes every char <= ' '.
    let start = b.iter().position(|&c| c > b' ')?;
    let end = b.iter().rposition(|&c| c > b' ')? + 1;
    let mut s = &b[start..end];
    let (neg, rest) = match s[0] {
        b'-' => (true, &s[1..]),
        b'+' => (false, &s[1..]),
        _ => (false, s),
    };
    let sign = if neg { -1.0f32 } else { 1.0 };
    if rest == b"NaN" {
        return Some(f32::NAN);
    }
    if rest == b"Infinity" {
        return Some(sign * f32::INFINITY);
    }
    if let Some(&c) = s.last() {
        if matches!(c, b'f' | b'F' | b'd' | b'D') {
            s = &s[..s.len() - 1];
        }
    }
    let (neg, body) = match s.first()? {
        b'-' => (true, &s[1..]),
        b'+' => (false, &s[1..]),
        _ => (false, s),
    };
    if body.len() > 2 && body[0] == b'0' && (body[1] == b'x' || body[1] == b'X') {
        let v = parse_hex(&body[2..])?;
        return Some(if neg { -v } else { v });
    }
    if !decimal_syntax(body) {
        return None;
    }
    let v: f32 = fast_float2::parse(body).ok()?;
    Some(if neg { -v } else { v })
}

/// `digits [. digits] [(e|E) [sign] digits]` with at least one digit in the significand.
fn decimal_syntax(b: &[u8]) -> bool {
    let mut i = 0;
    let mut digits = 0;
    while i < b.len() && b[i].is_ascii_digit() {
        i += 1;
        digits += 1;
    }
    if i < b.len() && b[i] == b'.' {
        i += 1;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
            digits += 1;
        }
    }
    if digits == 0 {
        return false;
    }
    if i < b.len() && (b[i] == b'e' || b[i] == b'E') {
        i += 1;
        if i < b.len() && (b[i] == b'+' || b[i] == b'-') {
            i += 1;
        }
        let e0 = i;
        while i < b.len() && b[i].is_ascii_digit() {
            i += 1;
        }
        if i == e0 {
            return false;
        }
    }
    i == b.len()
}

/// Hexadecimal float after `0x`: `h[.h]p[sign]d` (binary exponent required).
fn parse_hex(b: &[u8]) -> Option<f32> {
    let p = b.iter().position(|&c| c == b'p' || c == b'P')?;
    let (mant, exp) = (&b[..p], &b[p + 1..]);
    let exp = parse_i32(exp)?;
    let mut v = 0f64;
    let mut scale = 0i32;
    let mut seen_dot = false;
    let mut digits = 0;
    for &c in mant {
        if c == b'.' {
            if seen_dot {
                return None;
            }
            seen_dot = true;
            continue;
        }
        let d = (c as char).to_digit(16)? as f64;
        digits += 1;
        if v < 1e300 {
            v = v * 16.0 + d;
            if seen_dot {
                scale -= 4;
            }
        } else if !seen_dot {
            scale += 4;
        }
    }
    if digits == 0 {
        return None;
    }
    let e = (exp as i64 + scale as i64).clamp(-2000, 2000) as i32;
    Some((v * 2f64.powi(e)) as f32)
}

/// `Boolean.valueOf`: true only for `true` in any letter case; never an error.
#[inline]
pub fn parse_bool(b: &[u8]) -> bool {
    b.eq_ignore_ascii_case(b"true")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ints_like_java() {
        assert_eq!(parse_i32(b"0001"), Some(1));
        assert_eq!(parse_i32(b"+5"), Some(5));
        assert_eq!(parse_i32(b"-2147483648"), Some(i32::MIN));
        assert_eq!(parse_i32(b"2147483648"), None);
        assert_eq!(parse_i32(b"99999999999"), None);
        assert_eq!(parse_i32(b"4.0"), None);
        assert_eq!(parse_i32(b"1e3"), None);
        assert_eq!(parse_i32(b"-"), None);
        assert_eq!(parse_i32(b""), None);
    }

    #[test]
    fn floats_like_java() {
        assert_eq!(parse_f32(b"1"), Some(1.0));
        assert_eq!(parse_f32(b"1."), Some(1.0));
        assert_eq!(parse_f32(b".5"), Some(0.5));
        assert_eq!(parse_f32(b"+0.05"), Some(0.05));
        assert_eq!(parse_f32(b"-1e-3"), Some(-1e-3));
        assert_eq!(parse_f32(b"1.0f"), Some(1.0));
        assert_eq!(parse_f32(b"2D"), Some(2.0));
        assert_eq!(parse_f32(b"0x1p3"), Some(8.0));
        assert_eq!(parse_f32(b"-0x1.8p1"), Some(-3.0));
        assert_eq!(parse_f32(b" 2.5 "), Some(2.5));
        assert_eq!(parse_f32(b"Infinity"), Some(f32::INFINITY));
        assert!(parse_f32(b"NaN").unwrap().is_nan());
        for bad in [
            &b"inf"[..],
            b"nan",
            b"abc",
            b".",
            b"1e",
            b"e5",
            b"1.2.3",
            b"--1",
            b"0x1",
            b"",
            b"1ff",
        ] {
            assert_eq!(parse_f32(bad), None, "{:?}", std::str::from_utf8(bad));
        }
    }

    #[test]
    fn bools_like_java() {
        assert!(parse_bool(b"TRUE"));
        assert!(parse_bool(b"True"));
        assert!(!parse_bool(b"False"));
        assert!(!parse_bool(b"1"));
        assert!(!parse_bool(b"yes"));
    }
}
