//! Values of variables as written in an experiment file, and an order-keeping map.

use std::fmt;

use serde::de::{self, Deserialize, Deserializer, MapAccess, Visitor};

use cosim_fmi::description::BaseType;

/// A value of an FMI variable: a parameter's start value, a sweep point, an override.
///
/// TOML floats, integers, booleans and strings become `Real`, `Integer`, `Boolean` and
/// `String`. Integers are 32-bit like FMI's `fmi2Integer`.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

impl Value {
    /// The base type this value has as written (an `Integer` may still be given to a
    /// Real variable; resolution converts it).
    pub fn base_type(&self) -> BaseType {
        match self {
            Value::Real(_) => BaseType::Real,
            Value::Integer(_) => BaseType::Integer,
            Value::Boolean(_) => BaseType::Boolean,
            Value::String(_) => BaseType::String,
        }
    }

    /// Parses the value of a `--set` override: `true`/`false`, then a 32-bit integer,
    /// then a float; anything else is a string (surrounding quotes removed).
    pub fn parse_override(text: &str) -> Value {
        let text = text.trim();
        match text {
            "true" => return Value::Boolean(true),
            "false" => return Value::Boolean(false),
            _ => {}
        }
        if let Ok(i) = text.parse::<i32>() {
            return Value::Integer(i);
        }
        // Only things that look like numbers: `inf` or `nan` as a label stays a string.
        let numeric =
            text.starts_with(|c: char| c.is_ascii_digit() || matches!(c, '-' | '+' | '.'));
        if let Some(x) = numeric.then(|| text.parse::<f64>().ok()).flatten() {
            return Value::Real(x);
        }
        let unquoted = ['"', '\'']
            .iter()
            .find_map(|&q| text.strip_prefix(q).and_then(|t| t.strip_suffix(q)))
            .unwrap_or(text);
        Value::String(unquoted.to_string())
    }

    /// The number, for a Real or an Integer.
    pub fn as_real(&self) -> Option<f64> {
        match self {
            Value::Real(x) => Some(*x),
            Value::Integer(i) => Some(f64::from(*i)),
            _ => None,
        }
    }

    /// The boolean, for a Boolean.
    pub fn as_bool(&self) -> Option<bool> {
        match self {
            Value::Boolean(b) => Some(*b),
            _ => None,
        }
    }

    /// How the value reads in a message, e.g. `the Boolean true`.
    pub fn describe(&self) -> String {
        match self {
            Value::Real(x) => format!("the Real {x:?}"),
            Value::Integer(i) => format!("the Integer {i}"),
            Value::Boolean(b) => format!("the Boolean {b}"),
            Value::String(s) => format!("the String {s:?}"),
        }
    }
}

impl From<f64> for Value {
    fn from(x: f64) -> Value {
        Value::Real(x)
    }
}

impl From<i32> for Value {
    fn from(x: i32) -> Value {
        Value::Integer(x)
    }
}

impl From<bool> for Value {
    fn from(x: bool) -> Value {
        Value::Boolean(x)
    }
}

impl From<&str> for Value {
    fn from(x: &str) -> Value {
        Value::String(x.to_string())
    }
}

impl From<String> for Value {
    fn from(x: String) -> Value {
        Value::String(x)
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::Real(x) => write!(f, "{x:?}"),
            Value::Integer(i) => write!(f, "{i}"),
            Value::Boolean(b) => write!(f, "{b}"),
            Value::String(s) => write!(f, "{s:?}"),
        }
    }
}

impl<'de> Deserialize<'de> for Value {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct ValueVisitor;
        impl Visitor<'_> for ValueVisitor {
            type Value = Value;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a number, a boolean or a string")
            }
            fn visit_bool<E: de::Error>(self, v: bool) -> Result<Value, E> {
                Ok(Value::Boolean(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Value, E> {
                i32::try_from(v).map(Value::Integer).map_err(|_| {
                    E::custom(format!(
                        "integer {v} is outside the range of an FMI Integer (32-bit, {}..={}); \
                         write it as a float (e.g. {v}.0) if the variable is a Real",
                        i32::MIN,
                        i32::MAX
                    ))
                })
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Value, E> {
                match i64::try_from(v) {
                    Ok(v) => self.visit_i64(v),
                    Err(_) => Err(E::custom(format!(
                        "integer {v} is outside the range of an FMI Integer"
                    ))),
                }
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Value, E> {
                Ok(Value::Real(v))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Value, E> {
                Ok(Value::String(v.to_string()))
            }
            fn visit_string<E: de::Error>(self, v: String) -> Result<Value, E> {
                Ok(Value::String(v))
            }
        }
        deserializer.deserialize_any(ValueVisitor)
    }
}

/// A TOML table read in the order it is written (names are unique, TOML guarantees it).
#[derive(Debug, Clone, PartialEq)]
pub struct OrderedMap<V>(pub Vec<(String, V)>);

impl<V> Default for OrderedMap<V> {
    fn default() -> Self {
        OrderedMap(Vec::new())
    }
}

impl<V> OrderedMap<V> {
    pub fn get(&self, key: &str) -> Option<&V> {
        self.0.iter().find(|(k, _)| k == key).map(|(_, v)| v)
    }

    pub fn get_mut(&mut self, key: &str) -> Option<&mut V> {
        self.0.iter_mut().find(|(k, _)| k == key).map(|(_, v)| v)
    }

    /// Replaces the value of `key`, or appends it.
    pub fn insert(&mut self, key: String, value: V) {
        match self.get_mut(&key) {
            Some(v) => *v = value,
            None => self.0.push((key, value)),
        }
    }

    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.0.iter().map(|(k, _)| k.as_str())
    }

    pub fn iter(&self) -> impl Iterator<Item = (&str, &V)> {
        self.0.iter().map(|(k, v)| (k.as_str(), v))
    }

    pub fn values_mut(&mut self) -> impl Iterator<Item = &mut V> {
        self.0.iter_mut().map(|(_, v)| v)
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl<'de, V: Deserialize<'de>> Deserialize<'de> for OrderedMap<V> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct MapVisitor<V>(std::marker::PhantomData<V>);
        impl<'de, V: Deserialize<'de>> Visitor<'de> for MapVisitor<V> {
            type Value = OrderedMap<V>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a table")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut entries = Vec::new();
                while let Some((k, v)) = map.next_entry::<String, V>()? {
                    entries.push((k, v));
                }
                Ok(OrderedMap(entries))
            }
        }
        deserializer.deserialize_map(MapVisitor(std::marker::PhantomData))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn override_values_parse_as_bool_int_float_string() {
        assert_eq!(Value::parse_override("true"), Value::Boolean(true));
        assert_eq!(Value::parse_override(" false "), Value::Boolean(false));
        assert_eq!(Value::parse_override("-3"), Value::Integer(-3));
        assert_eq!(Value::parse_override("80.0"), Value::Real(80.0));
        assert_eq!(Value::parse_override("1e4"), Value::Real(1e4));
        assert_eq!(Value::parse_override(".5"), Value::Real(0.5));
        assert_eq!(
            Value::parse_override("trial 1"),
            Value::String("trial 1".into())
        );
        assert_eq!(Value::parse_override("\"42\""), Value::String("42".into()));
        assert_eq!(Value::parse_override("'x'"), Value::String("x".into()));
        assert_eq!(Value::parse_override("nan"), Value::String("nan".into()));
        // Too large for an FMI Integer: a Real.
        assert_eq!(Value::parse_override("3000000000"), Value::Real(3e9));
    }
}
