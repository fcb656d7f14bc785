//! The CSV files of a run folder, read by column name.

use super::{malformed, DataError};
use std::collections::HashMap;
use std::path::Path;

/// A CSV file of numbers with a header: columns by name, empty cells `None`.
pub(super) struct Table<'a> {
    pub(super) path: &'a Path,
    columns: HashMap<&'a str, usize>,
    width: usize,
    pub(super) rows: Vec<(usize, Vec<&'a str>)>,
}

impl<'a> Table<'a> {
    pub(super) fn parse(path: &'a Path, text: &'a str) -> Result<Self, DataError> {
        let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
        let (h, header) = lines.next().ok_or_else(|| malformed(path, 0, "empty file"))?;
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        let width = names.len();
        let mut columns = HashMap::with_capacity(width);
        for (k, name) in names.into_iter().enumerate() {
            if columns.insert(name, k).is_some() {
                return Err(malformed(path, h + 1, format!("column `{name}` appears twice")));
            }
        }
        let mut rows = Vec::new();
        for (k, line) in lines {
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            if cells.len() != width {
                return Err(malformed(path, k + 1, format!("{} cells, the header has {width}", cells.len())));
            }
            rows.push((k + 1, cells));
        }
        Ok(Self { path, columns, width, rows })
    }

    /// Cells a row has (the header's).
    pub(super) fn width(&self) -> usize {
        self.width
    }

    pub(super) fn column(&self, name: &str) -> Result<usize, DataError> {
        self.columns.get(name).copied().ok_or_else(|| malformed(self.path, 1, format!("no column `{name}`")))
    }

    pub(super) fn optional(&self, row: usize, column: usize) -> Result<Option<f64>, DataError> {
        let (line, cells) = &self.rows[row];
        match cells[column] {
            "" => Ok(None),
            cell => cell
                .parse::<f64>()
                .map(Some)
                .map_err(|_| malformed(self.path, *line, format!("`{cell}` is not a number"))),
        }
    }

    pub(super) fn number(&self, row: usize, column: usize) -> Result<f64, DataError> {
        self.optional(row, column)?.ok_or_else(|| malformed(self.path, self.rows[row].0, "an empty cell"))
    }

    pub(super) fn count(&self, row: usize, column: usize) -> Result<u64, DataError> {
        let (line, cells) = &self.rows[row];
        cells[column]
            .parse::<u64>()
            .map_err(|_| malformed(self.path, *line, format!("`{}` is not a count", cells[column])))
    }

    /// Columns `{prefix}x`, `{prefix}y` and, if present, `{prefix}z`.
    pub(super) fn axes(&self, prefix: &str) -> Result<Vec<usize>, DataError> {
        let mut axes = vec![self.column(&format!("{prefix}x"))?, self.column(&format!("{prefix}y"))?];
        if let Ok(z) = self.column(&format!("{prefix}z")) {
            axes.push(z);
        }
        Ok(axes)
    }

    pub(super) fn point(&self, row: usize, axes: &[usize]) -> Result<[f64; 3], DataError> {
        let mut p = [0.0; 3];
        for (c, &k) in p.iter_mut().zip(axes) {
            *c = self.number(row, k)?;
        }
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_by_name_empty_cells_and_errors_with_lines() {
        let p = Path::new("t.csv");
        let t = Table::parse(p, "a,b,c_x,c_y\n1,,3,4\n\n5,6,7,8\n").unwrap();
        let (a, b) = (t.column("a").unwrap(), t.column("b").unwrap());
        assert_eq!(t.optional(0, b).unwrap(), None);
        assert_eq!(t.number(1, b).unwrap(), 6.0);
        assert_eq!(t.count(1, a).unwrap(), 5);
        assert_eq!(t.point(1, &t.axes("c_").unwrap()).unwrap(), [7.0, 8.0, 0.0]);
        assert_eq!(t.number(0, b).unwrap_err().to_string(), "t.csv line 2: an empty cell");
        assert_eq!(t.column("z").unwrap_err().to_string(), "t.csv line 1: no column `z`");
        let e = Table::parse(p, "a,b\n1,2\n3\n").err().unwrap();
        assert_eq!(e.to_string(), "t.csv line 3: 1 cells, the header has 2");
        let t = Table::parse(p, "a\n1.5\nx\n").unwrap();
        assert_eq!(t.count(0, 0).unwrap_err().to_string(), "t.csv line 2: `1.5` is not a count");
        assert_eq!(t.number(1, 0).unwrap_err().to_string(), "t.csv line 3: `x` is not a number");
        assert_eq!(Table::parse(p, "").err().unwrap().to_string(), "t.csv: empty file");
    }
}
