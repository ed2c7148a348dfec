//! Parameter declarations: one [`Param`] per configuration key, with its dotted name, kind,
//! unit, doc line, bounds per element and the way to read and write it in its struct.
//!
//! The core's parameters are declared in [`crate::config::PARAMS`] (over
//! [`crate::config::Params`]); the host declares its own sections (mount, limits, robot, …)
//! with the same type over its run configuration. The TOML loader, `validate()`, the printed
//! configuration and the README's parameter table all read these declarations, so a
//! parameter's name, unit and bounds are written once.
//!
//! Bounds are inclusive and per element: `min`/`max` hold one value per element of a vector,
//! or a single value that holds for every element. Units are SI unless the unit says
//! otherwise; the frame of a vector is given in its doc line. The default of a parameter is
//! its value in each preset (`Params::paper`, `Params::contactus`), read through `get`.

/// Largest number of elements of a vector parameter (a 3x3 inertia).
pub const MAX_ELEMENTS: usize = 9;

/// What a parameter's value is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum Kind {
    /// A finite real number.
    Number,
    /// A non-negative integer.
    Integer,
    /// Exactly this many finite real numbers.
    Vector(usize),
    /// This many finite real numbers, or one number standing for all of them.
    NumberOrVector(usize),
    /// `true` or `false`.
    Bool,
    /// One of these names (lower case).
    Enum(&'static [&'static str]),
    /// A file path, relative to the configuration file's folder.
    Path,
}

/// A parameter's value, borrowed from the struct it lives in.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Value<'a> {
    /// [`Kind::Number`], or [`Kind::NumberOrVector`] given as one number.
    Number(f64),
    /// [`Kind::Integer`].
    Integer(u64),
    /// [`Kind::Vector`] or [`Kind::NumberOrVector`].
    Vector(&'a [f64]),
    /// [`Kind::Bool`].
    Bool(bool),
    /// [`Kind::Enum`]: the index of the name in the kind's list.
    Enum(usize),
    /// [`Kind::Path`].
    Text(&'a str),
}

/// Why a value is refused by its declaration.
#[derive(Clone, Copy, Debug, PartialEq)]
#[non_exhaustive]
pub enum Violation {
    /// The value does not have the declared kind (or length).
    Kind,
    /// Element `element` (0 for a scalar) is NaN or infinite.
    NotFinite {
        /// Index of the element.
        element: usize,
    },
    /// Element `element` (0 for a scalar) is outside `min ..= max`.
    OutOfRange {
        /// Index of the element.
        element: usize,
        /// The value.
        value: f64,
        /// Smallest allowed value of that element.
        min: f64,
        /// Largest allowed value of that element.
        max: f64,
    },
}

/// The declaration of one parameter of a configuration struct `T`.
#[derive(Clone, Copy, Debug)]
pub struct Param<T: 'static> {
    /// Dotted key, as in the TOML file (`safety.tau_max`): table path, then key.
    pub name: &'static str,
    /// What the value is.
    pub kind: Kind,
    /// Unit of the value (of every element), `1` for a dimensionless number, empty for a
    /// bool, enum or path.
    pub unit: &'static str,
    /// One line of documentation.
    pub doc: &'static str,
    /// Smallest allowed value per element (one value: for every element; empty: no bound).
    pub min: &'static [f64],
    /// Largest allowed value per element (one value: for every element; empty: no bound).
    pub max: &'static [f64],
    /// The parameter may be unset (`get` then gives `None`).
    pub optional: bool,
    /// Reads the value; `None` when an optional parameter is unset.
    pub get: fn(&T) -> Option<Value<'_>>,
    /// Writes a value of the declared kind (a value of another kind is ignored: callers check
    /// with [`Param::check`] first).
    pub set: fn(&mut T, Value<'_>),
}

fn bound(b: &[f64], i: usize, unbounded: f64) -> f64 {
    match b {
        [] => unbounded,
        [one] => *one,
        many => many.get(i).copied().unwrap_or(unbounded),
    }
}

impl<T> Param<T> {
    /// The inclusive bounds of element `i`.
    #[must_use]
    pub fn bounds(&self, i: usize) -> (f64, f64) {
        (bound(self.min, i, f64::NEG_INFINITY), bound(self.max, i, f64::INFINITY))
    }

    /// The number of elements of a value of this parameter (1 for a scalar).
    #[must_use]
    pub const fn elements(&self) -> usize {
        match self.kind {
            Kind::Vector(n) | Kind::NumberOrVector(n) => n,
            _ => 1,
        }
    }

    /// Checks `v` against the declared kind, length and bounds of every element.
    ///
    /// # Errors
    /// The first [`Violation`].
    pub fn check(&self, v: Value<'_>) -> Result<(), Violation> {
        match (self.kind, v) {
            (Kind::Number | Kind::NumberOrVector(_), Value::Number(x)) => self.check_elements(&[x]),
            (Kind::Integer, Value::Integer(i)) => self.check_elements(&[i as f64]),
            (Kind::Vector(n) | Kind::NumberOrVector(n), Value::Vector(xs)) if xs.len() == n => {
                self.check_elements(xs)
            }
            (Kind::Bool, Value::Bool(_)) | (Kind::Path, Value::Text(_)) => Ok(()),
            (Kind::Enum(names), Value::Enum(i)) if i < names.len() => Ok(()),
            _ => Err(Violation::Kind),
        }
    }

    fn check_elements(&self, xs: &[f64]) -> Result<(), Violation> {
        for (element, &value) in xs.iter().enumerate() {
            if !value.is_finite() {
                return Err(Violation::NotFinite { element });
            }
            let (min, max) = self.bounds(element);
            if !(value >= min && value <= max) {
                return Err(Violation::OutOfRange { element, value, min, max });
            }
        }
        Ok(())
    }

    /// `violation` in words, for an error message.
    #[must_use]
    pub fn explain(&self, violation: Violation) -> Explained<'_, T> {
        Explained { param: self, violation }
    }

    /// Checks the value `t` holds (an unset optional parameter passes).
    ///
    /// # Errors
    /// The first [`Violation`].
    pub fn check_in(&self, t: &T) -> Result<(), Violation> {
        match (self.get)(t) {
            Some(v) => self.check(v),
            None if self.optional => Ok(()),
            None => Err(Violation::Kind),
        }
    }
}

/// A [`Violation`] of a parameter, in words: `value out of range: element 5 of 7 is 87,
/// allowed 0 ..= 12 N m` ([`Param::explain`]).
#[derive(Clone, Copy, Debug)]
pub struct Explained<'a, T: 'static> {
    param: &'a Param<T>,
    violation: Violation,
}

impl<T> core::fmt::Display for Explained<'_, T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let p = self.param;
        let n = p.elements();
        match self.violation {
            Violation::NotFinite { element } if n > 1 => {
                write!(f, "element {} of {n} is not finite", element + 1)
            }
            Violation::NotFinite { .. } => f.write_str("value is not finite"),
            Violation::OutOfRange { element, value, min, max } => {
                if n > 1 {
                    write!(
                        f,
                        "value out of range: element {} of {n} is {value}, allowed {min} ..= {max}",
                        element + 1
                    )?;
                } else {
                    write!(f, "value out of range: {value} is outside {min} ..= {max}")?;
                }
                match p.unit {
                    "" | "1" => Ok(()),
                    unit => write!(f, " {unit}"),
                }
            }
            Violation::Kind => f.write_str("value of the wrong kind"),
        }
    }
}

/// A field type a [`Param`] can read and write: its kind follows from its Rust type.
pub trait Field {
    /// The kind of a value of this type.
    const KIND: Kind;
    /// May be unset (an `Option`).
    const OPTIONAL: bool = false;
    /// The value, `None` when unset.
    fn value(&self) -> Option<Value<'_>>;
    /// Takes a value of [`Field::KIND`]; ignores any other.
    fn assign(&mut self, v: Value<'_>);
}

impl Field for f64 {
    const KIND: Kind = Kind::Number;
    fn value(&self) -> Option<Value<'_>> {
        Some(Value::Number(*self))
    }
    fn assign(&mut self, v: Value<'_>) {
        if let Value::Number(x) = v {
            *self = x;
        }
    }
}

impl Field for bool {
    const KIND: Kind = Kind::Bool;
    fn value(&self) -> Option<Value<'_>> {
        Some(Value::Bool(*self))
    }
    fn assign(&mut self, v: Value<'_>) {
        if let Value::Bool(b) = v {
            *self = b;
        }
    }
}

macro_rules! integer_field {
    ($($t:ty),*) => {$(
        impl Field for $t {
            const KIND: Kind = Kind::Integer;
            fn value(&self) -> Option<Value<'_>> {
                Some(Value::Integer(*self as u64))
            }
            fn assign(&mut self, v: Value<'_>) {
                if let Value::Integer(i) = v && let Ok(i) = <$t>::try_from(i) {
                    *self = i;
                }
            }
        }
    )*};
}
integer_field!(u32, usize);

impl<const N: usize> Field for [f64; N] {
    const KIND: Kind = Kind::Vector(N);
    fn value(&self) -> Option<Value<'_>> {
        Some(Value::Vector(self))
    }
    fn assign(&mut self, v: Value<'_>) {
        if let Value::Vector(xs) = v
            && xs.len() == N
        {
            self.copy_from_slice(xs);
        }
    }
}

impl<F: Field + Default> Field for Option<F> {
    const KIND: Kind = F::KIND;
    const OPTIONAL: bool = true;
    fn value(&self) -> Option<Value<'_>> {
        self.as_ref().and_then(F::value)
    }
    fn assign(&mut self, v: Value<'_>) {
        self.get_or_insert_with(F::default).assign(v);
    }
}

/// An enum configured by name: its variants and their lower-case names, in one list.
pub trait Named: Sized + Copy + PartialEq + 'static {
    /// Every variant, in the order of [`Named::NAMES`].
    const ALL: &'static [Self];
    /// The name of each variant, as the configuration and the command line spell it.
    const NAMES: &'static [&'static str];

    /// The variant's name.
    #[must_use]
    fn name(self) -> &'static str {
        let i = Self::ALL.iter().position(|v| *v == self).unwrap_or(0);
        Self::NAMES.get(i).copied().unwrap_or("")
    }

    /// The variant of a name (compared without case).
    #[must_use]
    fn from_name(name: &str) -> Option<Self> {
        let i = Self::NAMES.iter().position(|n| n.eq_ignore_ascii_case(name.trim()))?;
        Self::ALL.get(i).copied()
    }
}

impl<E: Named> Field for E {
    const KIND: Kind = Kind::Enum(E::NAMES);
    fn value(&self) -> Option<Value<'_>> {
        Some(Value::Enum(Self::ALL.iter().position(|v| v == self).unwrap_or(0)))
    }
    fn assign(&mut self, v: Value<'_>) {
        if let Value::Enum(i) = v
            && let Some(e) = Self::ALL.get(i)
        {
            *self = *e;
        }
    }
}

/// Declares the variants and names of a [`Named`] enum in one list.
#[macro_export]
macro_rules! named {
    ($t:ty { $($v:ident => $name:literal),+ $(,)? }) => {
        impl $crate::param::Named for $t {
            const ALL: &'static [Self] = &[$(<$t>::$v),+];
            const NAMES: &'static [&'static str] = &[$($name),+];
        }
    };
}

/// The kind of the field a getter returns a reference to (for declarations: the kind follows
/// from the field's type).
#[must_use]
pub const fn kind_of<T, F: Field>(_field: fn(&T) -> &F) -> (Kind, bool) {
    (F::KIND, F::OPTIONAL)
}
