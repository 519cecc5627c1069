//! Positional RPC arguments, read with errors that name the method, the
//! argument and what was expected. Trailing arguments may be omitted where
//! the Python client has a default.

use crate::rpc::{from_value, kind};
use rmpv::Value;
use serde::de::DeserializeOwned;

pub(crate) struct Args<'a> {
    method: &'a str,
    params: std::vec::IntoIter<Value>,
    index: usize,
}

pub(crate) type ArgResult<T> = Result<T, String>;

impl<'a> Args<'a> {
    pub fn new(method: &'a str, params: Vec<Value>) -> Self {
        Self {
            method,
            params: params.into_iter(),
            index: 0,
        }
    }

    fn next(&mut self) -> Option<Value> {
        self.index += 1;
        self.params.next()
    }

    fn bad(&self, name: &str, expected: &str, got: &Value) -> String {
        format!(
            "{}: argument {} ({name}) must be {expected}, got {}",
            self.method,
            self.index,
            if matches!(got, Value::Map(_) | Value::Array(_) | Value::Binary(_)) {
                kind(got).to_string()
            } else {
                format!("{} {got}", kind(got))
            }
        )
    }

    /// The argument `name` broke a rule: `must` says which.
    fn must(&self, name: &str, must: &str, v: f64) -> String {
        format!(
            "{}: argument {} ({name}) must {must}, got {v}",
            self.method, self.index
        )
    }

    fn missing(&self, name: &str) -> String {
        format!("{}: missing argument {} ({name})", self.method, self.index)
    }

    /// A number (int or float).
    pub fn num(&mut self, name: &str) -> ArgResult<f64> {
        match self.next() {
            None => Err(self.missing(name)),
            Some(v) => as_num(&v).ok_or_else(|| self.bad(name, "a number", &v)),
        }
    }

    pub fn num_or(&mut self, name: &str, default: f64) -> ArgResult<f64> {
        match self.next() {
            None | Some(Value::Nil) => Ok(default),
            Some(v) => as_num(&v).ok_or_else(|| self.bad(name, "a number", &v)),
        }
    }

    /// A number that must be finite.
    pub fn finite(&mut self, name: &str) -> ArgResult<f64> {
        let v = self.num(name)?;
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.must(name, "be finite", v))
        }
    }

    /// A duration in seconds: finite and >= 0.
    pub fn seconds(&mut self, name: &str) -> ArgResult<f64> {
        let v = self.finite(name)?;
        if v >= 0.0 {
            Ok(v)
        } else {
            Err(self.must(name, "be >= 0 seconds", v))
        }
    }

    pub fn int(&mut self, name: &str) -> ArgResult<i64> {
        let v = self.num(name)?;
        if v.fract() == 0.0 && v.abs() < 9.0e15 {
            Ok(v as i64)
        } else {
            Err(self.must(name, "be an integer", v))
        }
    }

    pub fn int_or(&mut self, name: &str, default: i64) -> ArgResult<i64> {
        if self.params.len() == 0 {
            self.index += 1;
            return Ok(default);
        }
        self.int(name)
    }

    pub fn bool(&mut self, name: &str) -> ArgResult<bool> {
        match self.next() {
            None => Err(self.missing(name)),
            Some(Value::Boolean(b)) => Ok(b),
            Some(v) => Err(self.bad(name, "a bool", &v)),
        }
    }

    pub fn bool_or(&mut self, name: &str, default: bool) -> ArgResult<bool> {
        match self.next() {
            None | Some(Value::Nil) => Ok(default),
            Some(Value::Boolean(b)) => Ok(b),
            Some(v) => Err(self.bad(name, "a bool", &v)),
        }
    }

    pub fn str(&mut self, name: &str) -> ArgResult<String> {
        match self.next() {
            None => Err(self.missing(name)),
            Some(v) => as_str(v).map_err(|v| self.bad(name, "a string", &v)),
        }
    }

    pub fn str_or(&mut self, name: &str, default: &str) -> ArgResult<String> {
        match self.next() {
            None | Some(Value::Nil) => Ok(default.to_string()),
            Some(v) => as_str(v).map_err(|v| self.bad(name, "a string", &v)),
        }
    }

    /// An AirSim struct (a map) or a list of them.
    pub fn value<T: DeserializeOwned>(&mut self, name: &str) -> ArgResult<T> {
        match self.next() {
            None => Err(self.missing(name)),
            Some(v) => from_value(v)
                .map_err(|e| format!("{}: argument {} ({name}): {e}", self.method, self.index)),
        }
    }

    pub fn value_or<T: DeserializeOwned>(&mut self, name: &str, default: T) -> ArgResult<T> {
        if self.params.len() == 0 {
            self.index += 1;
            return Ok(default);
        }
        self.value(name)
    }
}

fn as_num(v: &Value) -> Option<f64> {
    match v {
        Value::Integer(i) => i.as_f64(),
        Value::F32(f) => Some(*f as f64),
        Value::F64(f) => Some(*f),
        _ => None,
    }
}

fn as_str(v: Value) -> Result<String, Value> {
    match v {
        Value::String(s) if s.is_str() => Ok(s.into_str().unwrap_or_default()),
        // Camera names may come as numbers from old scripts (`"0"` vs `0`).
        Value::Integer(i) => Ok(i.to_string()),
        other => Err(other),
    }
}
