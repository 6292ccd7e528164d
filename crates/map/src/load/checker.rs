//! The problem collector every check writes to: the file's name, the problems so far, and how
//! to name a line of the file's text and the navigation graph's items. Also the small
//! conversions from the file's number arrays.

use std::collections::HashMap;

use super::problem::{Problem, Severity};
use crate::geometry::{Point, Rect};

pub(super) struct Checker {
    pub(super) file: String,
    pub(super) problems: Vec<Problem>,
    /// Byte offset of each line of the file's text (empty without a text).
    pub(super) line_starts: Vec<usize>,
    /// How problems name the navigation graph's nodes (by id) and edges (in model order).
    pub(super) node_items: HashMap<String, String>,
    pub(super) edge_items: Vec<String>,
}

pub(super) fn rect_of(v: &[f64; 4]) -> Rect {
    Rect::from_corners(Point::new(v[0], v[1]), Point::new(v[2], v[3]))
}

pub(super) fn pt(v: &[f64; 2]) -> Point {
    Point::new(v[0], v[1])
}

pub(super) fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl Checker {
    pub(super) fn err(
        &mut self,
        floor: Option<i32>,
        item: impl Into<String>,
        message: impl Into<String>,
    ) {
        self.report(Severity::Error, floor, item.into(), message.into());
    }

    pub(super) fn warn(
        &mut self,
        floor: Option<i32>,
        item: impl Into<String>,
        message: impl Into<String>,
    ) {
        self.report(Severity::Warning, floor, item.into(), message.into());
    }

    fn report(&mut self, severity: Severity, floor: Option<i32>, item: String, message: String) {
        self.problems.push(Problem {
            severity,
            file: self.file.clone(),
            floor,
            item,
            message,
        });
    }

    /// ` (line N)` for a span of the file's text, or nothing without a text.
    pub(super) fn line(&self, span: std::ops::Range<usize>) -> String {
        if self.line_starts.is_empty() || span.is_empty() {
            return String::new();
        }
        let line = self.line_starts.partition_point(|&s| s <= span.start);
        format!(" (line {line})")
    }
}
