//! Markdown tables for reports, the README and the docs: the first column left-aligned (more
//! with [`Table::left`]), the rest right-aligned (numbers), padded so the source reads as a
//! table too.

/// A Markdown table.
pub struct Table {
    head: Vec<String>,
    rows: Vec<Vec<String>>,
    /// Which columns are left-aligned.
    left: Vec<bool>,
}

impl Table {
    pub fn new(head: &[&str]) -> Self {
        Self {
            head: head.iter().map(|s| s.to_string()).collect(),
            rows: Vec::new(),
            left: (0..head.len()).map(|i| i == 0).collect(),
        }
    }

    /// Left-aligns the first `n` columns (text rather than numbers).
    pub fn left(mut self, n: usize) -> Self {
        self.left = (0..self.head.len()).map(|i| i < n).collect();
        self
    }

    /// Left-aligns exactly these columns.
    pub fn left_columns(mut self, columns: &[usize]) -> Self {
        self.left = (0..self.head.len()).map(|i| columns.contains(&i)).collect();
        self
    }

    pub fn row(&mut self, cells: Vec<String>) {
        self.rows.push(cells);
    }

    pub fn render(&self) -> String {
        let n = self.head.len();
        let mut w: Vec<usize> = self.head.iter().map(|h| h.chars().count()).collect();
        for r in &self.rows {
            for (i, c) in r.iter().enumerate().take(n) {
                w[i] = w[i].max(c.chars().count());
            }
        }
        let line = |cells: &[String]| {
            let mut s = String::from("|");
            for (i, width) in w.iter().enumerate() {
                let c = cells.get(i).map(String::as_str).unwrap_or("");
                let pad = width - c.chars().count();
                if self.left[i] {
                    s += &format!(" {c}{} |", " ".repeat(pad));
                } else {
                    s += &format!(" {}{c} |", " ".repeat(pad));
                }
            }
            s + "\n"
        };
        let mut s = line(&self.head);
        s += "|";
        for (i, width) in w.iter().enumerate() {
            s += &if self.left[i] {
                format!(" {} |", "-".repeat(*width))
            } else {
                format!(" {}: |", "-".repeat(width.saturating_sub(1).max(1)))
            };
        }
        s += "\n";
        for r in &self.rows {
            s += &line(r);
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_renders_markdown() {
        let mut t = Table::new(&["a", "b"]);
        t.row(vec!["x".into(), "12".into()]);
        assert_eq!(t.render(), "| a |  b |\n| - | -: |\n| x | 12 |\n");
        let mut t = Table::new(&["a", "b"]).left(2);
        t.row(vec!["x".into(), "12".into()]);
        assert_eq!(t.render(), "| a | b  |\n| - | -- |\n| x | 12 |\n");
    }
}
