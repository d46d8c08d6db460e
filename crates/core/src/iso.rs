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

    /// Whether the closed value range `[lo, hi]` lies wholly in class `c`, i.e. no value of a
    /// cell whose corners span `[lo, hi]` can leave `c` (trilinear interpolation stays inside
    /// the corners' range).
    #[inline(always)]
    pub fn range_in_class(&self, lo: f32, hi: f32, c: Class) -> bool {
        self.class(lo) == c && self.class(hi) == c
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

#[cfg(test)]
mod tests {
    use super::*;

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
        assert!(iso.range_in_class(200.0, 1000.0, 1));
        assert!(!iso.range_in_class(100.0, 1000.0, 1));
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
