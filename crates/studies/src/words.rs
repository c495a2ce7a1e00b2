//! Inputs that take one of a few words (`--model hard-sphere`,
//! `model="maxwell"`): each such type lists its words once ([`Word`]),
//! parses them with [`std::str::FromStr`] (the message of a wrong word is
//! the same in the command and in Python) and serialises as its word.

use std::fmt;

/// A word that is not one of an input's words.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid {what} = {given}: must be {allowed}")]
pub struct WordError {
    /// The input ("model").
    pub what: &'static str,
    /// The word given.
    pub given: String,
    /// The words allowed, in words ("hard-sphere or maxwell").
    pub allowed: String,
}

/// A type whose values are named by words.
pub trait Word: Sized + Copy + PartialEq + 'static {
    /// The input's name in messages ("model").
    const WHAT: &'static str;
    /// Every value, in the order of [`Word::WORDS`].
    const ALL: &'static [Self];
    /// Their words (the flags' values, Python's strings, the JSON's names).
    const WORDS: &'static [&'static str];

    /// The word of this value.
    fn word(self) -> &'static str {
        let i = Self::ALL
            .iter()
            .position(|v| *v == self)
            .expect("every value is listed");
        Self::WORDS[i]
    }
}

/// "a, b or c".
fn list(words: &[&str]) -> String {
    match words {
        [] => String::new(),
        [one] => (*one).to_string(),
        [init @ .., last] => format!("{} or {last}", init.join(", ")),
    }
}

/// The value named `s` (surrounding blanks ignored).
pub fn parse<T: Word>(s: &str) -> Result<T, WordError> {
    let t = s.trim();
    T::WORDS
        .iter()
        .position(|w| *w == t)
        .map(|i| T::ALL[i])
        .ok_or_else(|| WordError {
            what: T::WHAT,
            given: s.to_string(),
            allowed: list(T::WORDS),
        })
}

/// Writes the word of `v` (for `Display`).
pub fn fmt<T: Word>(v: T, f: &mut fmt::Formatter<'_>) -> fmt::Result {
    f.write_str(v.word())
}

/// Implements [`Word`], `FromStr`, `Display`, and serde as the word, for a
/// field-less enum: `words!(Model, "model", HardSphere => "hard-sphere", …)`.
#[macro_export]
#[doc(hidden)]
macro_rules! words {
    ($t:ty, $what:literal, $($v:ident => $w:literal),+ $(,)?) => {
        impl $crate::words::Word for $t {
            const WHAT: &'static str = $what;
            const ALL: &'static [Self] = &[$(<$t>::$v),+];
            const WORDS: &'static [&'static str] = &[$($w),+];
        }
        impl ::std::str::FromStr for $t {
            type Err = $crate::words::WordError;
            fn from_str(s: &str) -> Result<Self, Self::Err> {
                $crate::words::parse(s)
            }
        }
        impl ::std::fmt::Display for $t {
            fn fmt(&self, f: &mut ::std::fmt::Formatter<'_>) -> ::std::fmt::Result {
                $crate::words::fmt(*self, f)
            }
        }
        impl ::serde::Serialize for $t {
            fn serialize<S: ::serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str($crate::words::Word::word(*self))
            }
        }
        impl<'de> ::serde::Deserialize<'de> for $t {
            fn deserialize<D: ::serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let s = <::std::borrow::Cow<'de, str> as ::serde::Deserialize>::deserialize(d)?;
                $crate::words::parse(&s).map_err(::serde::de::Error::custom)
            }
        }
    };
}

/// The engine's clock (a type of `granular-dsmc`, named here).
impl Word for granular_dsmc::Clock {
    const WHAT: &'static str = "clock";
    const ALL: &'static [Self] = &[granular_dsmc::Clock::Mean, granular_dsmc::Clock::Poisson];
    const WORDS: &'static [&'static str] = &["mean", "poisson"];
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cooling::Model;

    #[test]
    fn words_parse_print_and_refuse() {
        assert_eq!("maxwell".parse::<Model>().unwrap(), Model::Maxwell);
        assert_eq!(" hard-sphere ".parse::<Model>().unwrap(), Model::HardSphere);
        assert_eq!(Model::Maxwell.to_string(), "maxwell");
        let e = "sticky".parse::<Model>().unwrap_err();
        assert_eq!(
            e.to_string(),
            "invalid model = sticky: must be hard-sphere or maxwell"
        );
        assert_eq!(
            parse::<granular_dsmc::Clock>("poisson").unwrap(),
            granular_dsmc::Clock::Poisson
        );
        assert_eq!(list(&["a", "b", "c"]), "a, b or c");
        // serde writes and reads the word
        assert_eq!(
            serde_json::to_string(&Model::HardSphere).unwrap(),
            "\"hard-sphere\""
        );
        let m: Model = serde_json::from_str("\"maxwell\"").unwrap();
        assert_eq!(m, Model::Maxwell);
        let e = serde_json::from_str::<Model>("\"x\"").unwrap_err();
        assert!(
            e.to_string().contains("must be hard-sphere or maxwell"),
            "{e}"
        );
    }
}
