use crate::Error;

/// A class index: which gap between thresholds a value falls in.
///
/// Class `c` holds the values `v` with `iso[c-1] <= v < iso[c]` (class 0 is below every
/// threshold, class `len` at or above every one). A value exactly on a threshold belongs to
/// the class above it.
pub type Class = u8;

/// A non-empty set of distinct, finite iso thresholds, kept sorted ascending.
#[derive(Debug, Clone, PartialEq)]
pub struct IsoSet {
    values: Vec<f32>,
}

impl IsoSet {
    /// The most thresholds a set may hold (classes are numbered in a `u8`).
    pub const MAX: usize = 254;

    /// Validates and sorts `values`.
    pub fn new(values: &[f32]) -> Result<Self, Error> {
        if values.is_empty() {
            return Err(Error::NoIso);
        }
        if values.len() > Self::MAX {
            return Err(Error::TooManyIso {
                count: values.len(),
                max: Self::MAX,
            });
        }
        if let Some(&value) = values.iter().find(|v| !v.is_finite()) {
            return Err(Error::NonFiniteIso { value });
        }
        let mut sorted = values.to_vec();
        sorted.sort_by(f32::total_cmp);
        if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
            return Err(Error::DuplicateIso { value: w[0] });
        }
        Ok(IsoSet { values: sorted })
    }

    /// The thresholds, ascending.
    #[inline]
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// How many thresholds there are.
    #[inline]
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// Always false: a set holds at least one threshold.
    #[inline]
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The class of `v`. NaN falls in class 0, like a value below every threshold.
    #[inline(always)]
    pub fn class(&self, v: f32) -> Class {
        // Few thresholds in practice: a linear count beats a binary search.
        self.values.iter().filter(|&&t| t <= v).count() as Class
    }

    /// The class of every value below all thresholds: what a ray starting outside the volume
    /// is in (air, for CT).
    #[inline]
    pub fn outside_class(&self) -> Class {
        0
    }

    /// The bounds of class `c`, for testing many values against one class.
    #[inline]
    pub fn bounds(&self, c: Class) -> ClassBounds {
        let c = c as usize;
        ClassBounds {
            below: c.checked_sub(1).and_then(|i| self.values.get(i).copied()),
            above: self.values.get(c).copied(),
        }
    }

    /// The index of the threshold a value leaving class `from` for class `to` crosses first
    /// (`from != to`): the class' upper bound when going up, its lower bound when going down.
    #[inline(always)]
    pub fn boundary(&self, from: Class, to: Class) -> usize {
        debug_assert_ne!(from, to);
        if to > from {
            from as usize
        } else {
            from as usize - 1
        }
    }
}

/// The thresholds around one class ([`IsoSet::bounds`]): `v` is in the class when
/// `below <= v < above` (a missing bound always holds; NaN is in class 0 only, as
/// [`IsoSet::class`] has it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClassBounds {
    below: Option<f32>,
    above: Option<f32>,
}

impl ClassBounds {
    /// Whether `v` is in the class: [`IsoSet::class`] of `v` is it.
    #[inline(always)]
    // "Not a <= v" on purpose: true for a NaN `v`, which `v < a` is not.
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    pub fn contains(&self, v: f32) -> bool {
        self.below.is_none_or(|b| b <= v) && self.above.is_none_or(|a| !(a <= v))
    }

    /// Whether the closed value range `[lo, hi]` lies wholly in the class, i.e. no value of a
    /// cell whose corners span `[lo, hi]` can leave it (trilinear interpolation stays inside
    /// the corners' range).
    #[inline(always)]
    pub fn contains_range(&self, lo: f32, hi: f32) -> bool {
        self.contains(lo) && self.contains(hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_bounds_agree_with_classes() {
        let values = [
            f32::NEG_INFINITY,
            -2.0,
            -1.0,
            -0.0,
            0.0,
            0.5,
            1.0,
            3.0,
            f32::INFINITY,
            f32::NAN,
        ];
        for thresholds in [vec![0.0], vec![-1.0, 1.0], vec![-1.0, 0.5, 3.0]] {
            let iso = IsoSet::new(&thresholds).unwrap();
            for c in 0..=iso.len() as Class {
                let b = iso.bounds(c);
                for &v in &values {
                    assert_eq!(b.contains(v), iso.class(v) == c, "{thresholds:?} {c} {v}");
                    for &w in &values {
                        let both = iso.class(v) == c && iso.class(w) == c;
                        assert_eq!(b.contains_range(v, w), both, "{thresholds:?} {c} {v} {w}");
                    }
                }
            }
        }
    }

    #[test]
    fn classes_and_boundaries() {
        let iso = IsoSet::new(&[1100.0, 150.0]).unwrap();
        assert_eq!(iso.values(), &[150.0, 1100.0]);
        assert_eq!(iso.class(-1000.0), 0);
        assert_eq!(iso.class(150.0), 1);
        assert_eq!(iso.class(300.0), 1);
        assert_eq!(iso.class(2000.0), 2);
        assert_eq!(iso.class(f32::NAN), 0);
        assert_eq!(iso.boundary(1, 0), 0);
        assert_eq!(iso.boundary(1, 2), 1);
        assert_eq!(iso.boundary(0, 2), 0);
        assert!(iso.bounds(1).contains_range(200.0, 1000.0));
        assert!(!iso.bounds(1).contains_range(100.0, 1000.0));
    }

    #[test]
    fn rejects_bad_thresholds() {
        assert_eq!(IsoSet::new(&[]), Err(Error::NoIso));
        assert!(matches!(
            IsoSet::new(&[f32::NAN]),
            Err(Error::NonFiniteIso { .. })
        ));
        assert_eq!(
            IsoSet::new(&[3.0, 3.0]),
            Err(Error::DuplicateIso { value: 3.0 })
        );
    }
}
