//! Text in SVG: escaping, width estimates for layout, and pixel coordinates as compact text.

/// Escape `&`, `<`, `>`, `"` and `'` for XML text and attribute values.
pub fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // Control characters other than tab/newline are not allowed in XML 1.0.
            c if (c as u32) < 0x20 && c != '\t' && c != '\n' && c != '\r' => {}
            c => out.push(c),
        }
    }
    out
}

/// Rough rendered width of `s` in px at `size` px (sans-serif, ~0.6 em per character).
pub(super) fn text_width(s: &str, size: f64) -> f64 {
    s.chars().count() as f64 * size * 0.6
}

pub(super) fn truncate_to_width(s: &str, size: f64, max_w: f64) -> String {
    if text_width(s, size) <= max_w {
        return s.to_string();
    }
    let n = ((max_w / (size * 0.6)).floor() as usize).max(2) - 1;
    let mut t: String = s.chars().take(n).collect();
    t.push('…');
    t
}

// ---------------------------------------------------------------------------------------------
// Decimation

pub(super) fn fmt_px(v: f64) -> String {
    let v = v.clamp(-1e7, 1e7);
    let s = format!("{v:.1}");
    let s = s.strip_suffix(".0").unwrap_or(&s);
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}
