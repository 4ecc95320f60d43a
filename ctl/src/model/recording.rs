//! A recorded run as `exoctl record` and `exoctl sim run` write it: a CSV header of named
//! columns and one row of numbers and words per cycle.

use std::path::Path;

use crate::error::CtlError;

fn rejected(message: String) -> CtlError {
    CtlError::Rejected { message }
}

/// A recording read whole.
#[derive(Debug, Clone)]
pub struct Recording {
    file: String,
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Recording {
    /// Reads `path`.
    ///
    /// # Errors
    /// [`CtlError::Rejected`] naming the file when it cannot be read or is empty.
    pub fn read(path: &Path) -> Result<Recording, CtlError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| rejected(format!("{file}: cannot read: {e}")))?;
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header = lines
            .next()
            .ok_or_else(|| rejected(format!("{file}: empty")))?
            .split(',')
            .map(|c| c.trim().to_string())
            .collect();
        let rows = lines
            .map(|l| l.split(',').map(|c| c.trim().to_string()).collect())
            .collect();
        Ok(Recording { file, header, rows })
    }

    /// The file, as given.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The index of column `name`.
    ///
    /// # Errors
    /// [`CtlError::Rejected`] naming the file and the column when there is none.
    pub fn column(&self, name: &str) -> Result<usize, CtlError> {
        self.header
            .iter()
            .position(|c| c == name)
            .ok_or_else(|| rejected(format!("{}: no {name} column", self.file)))
    }

    /// The rows, each with its line number in the file.
    pub fn rows(&self) -> impl Iterator<Item = Row<'_>> {
        self.rows.iter().enumerate().map(|(i, cells)| Row {
            file: &self.file,
            line: i + 2,
            cells,
        })
    }
}

/// One row of a [`Recording`].
#[derive(Debug, Clone, Copy)]
pub struct Row<'a> {
    file: &'a str,
    line: usize,
    cells: &'a [String],
}

impl Row<'_> {
    /// The text of column `i` ("" past the row's end).
    pub fn text(&self, i: usize) -> &str {
        self.cells.get(i).map_or("", String::as_str)
    }

    /// The number in column `i`.
    ///
    /// # Errors
    /// [`CtlError::Rejected`] naming the file, the line and the text when it is not one.
    pub fn number(&self, i: usize) -> Result<f64, CtlError> {
        self.text(i).parse::<f64>().map_err(|_| {
            rejected(format!(
                "{}: row {}: {:?} is not a number",
                self.file,
                self.line,
                self.text(i)
            ))
        })
    }
}
