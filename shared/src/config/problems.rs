//! Every problem of a configuration file, collected section by section so that a file is
//! reported whole, not one error at a time.

use std::path::{Path, PathBuf};

use super::ConfigError;

/// A number as a person writes it: plain, or in exponent form when very large or small.
pub fn num(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && a.is_finite() && !(1e-4..1e7).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// One key at fault.
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// The key path, e.g. `servo.channels[2].gain`.
    pub key: String,
    pub message: String,
}

/// The problems found so far in one file.
pub struct Problems {
    path: PathBuf,
    list: Vec<Problem>,
    /// Prepended to every key: `finger.` or `finger[2].` while a finger is checked.
    scope: String,
}

impl Problems {
    pub fn new(path: &Path) -> Self {
        Problems {
            path: path.to_path_buf(),
            list: Vec::new(),
            scope: String::new(),
        }
    }

    /// Problems already found (the parse's), to finish with.
    pub fn from_list(path: &Path, list: Vec<Problem>) -> Self {
        Problems {
            path: path.to_path_buf(),
            list,
            scope: String::new(),
        }
    }

    /// The path of the file (relative names in it are relative to its directory).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Prepend `scope` to the keys of the problems noted from now on; the previous scope.
    pub fn scope(&mut self, scope: impl Into<String>) -> String {
        std::mem::replace(&mut self.scope, scope.into())
    }

    /// Note a problem with `key` (within the scope; an empty key names the scope itself).
    pub fn add(&mut self, key: impl Into<String>, message: impl Into<String>) {
        let key = key.into();
        let key = if key.is_empty() {
            self.scope.trim_end_matches('.').to_string()
        } else {
            format!("{}{key}", self.scope)
        };
        let problem = Problem {
            key,
            message: message.into(),
        };
        // A section shared by several fingers reports its problem once.
        if !self.list.contains(&problem) {
            self.list.push(problem);
        }
    }

    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// Problems found so far (a section compares it before and after its own checks).
    pub fn count(&self) -> usize {
        self.list.len()
    }

    /// `v` if it is finite and in `[lo, hi]`, else a problem naming the range and `unit`.
    pub fn range(&mut self, key: &str, v: f64, lo: f64, hi: f64, unit: &str) -> Option<f64> {
        if v.is_finite() && (lo..=hi).contains(&v) {
            Some(v)
        } else {
            self.add(
                key,
                format!("must be {} to {}{unit}, got {}", num(lo), num(hi), num(v)),
            );
            None
        }
    }

    /// `v` if it is finite, positive and at most `hi`.
    pub fn positive(&mut self, key: &str, v: f64, hi: f64, unit: &str) -> Option<f64> {
        if v.is_finite() && v > 0.0 && v <= hi {
            Some(v)
        } else {
            self.add(
                key,
                format!(
                    "must be a positive number up to {}{unit}, got {}",
                    num(hi),
                    num(v)
                ),
            );
            None
        }
    }

    /// `v` (or `default` when absent) with `len` finite entries.
    pub fn vector(
        &mut self,
        key: &str,
        v: Option<&Vec<f64>>,
        default: Vec<f64>,
        len: usize,
        what: &str,
    ) -> Option<Vec<f64>> {
        let v = v.cloned().unwrap_or(default);
        if v.len() != len {
            self.add(
                key,
                format!("expected {len} entries ({what}), got {}", v.len()),
            );
            return None;
        }
        if let Some(bad) = v.iter().find(|x| !x.is_finite()) {
            self.add(key, format!("entries must be finite, got {bad}"));
            return None;
        }
        Some(v)
    }

    /// Ok with `value` when nothing was found, else every problem at once.
    pub fn finish<T>(self, value: Option<T>) -> Result<T, ConfigError> {
        let mut list = self.list;
        match (list.len(), value) {
            (0, Some(v)) => Ok(v),
            (0, None) => Err(ConfigError::Invalid {
                path: self.path,
                key: "(file)".into(),
                message: "the configuration is incomplete".into(),
            }),
            (1, _) => {
                let p = list.remove(0);
                Err(ConfigError::Invalid {
                    path: self.path,
                    key: p.key,
                    message: p.message,
                })
            }
            _ => Err(ConfigError::Many {
                path: self.path,
                problems: list,
            }),
        }
    }
}
