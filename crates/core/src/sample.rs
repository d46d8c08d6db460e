/// A stored voxel sample type.
///
/// Volumes keep the type the scanner wrote (a CT is usually `i16`), because memory
/// bandwidth, not arithmetic, is what a ray caster pays for. Values are converted to `f32`
/// only at the point of use. Every conversion is exact for the integer types listed here.
pub trait Sample: Copy + Send + Sync + PartialOrd + std::fmt::Debug + 'static {
    /// The type's tag, for reports and dispatch.
    const TYPE: SampleType;
    /// The sample as a physical value.
    fn to_f32(self) -> f32;
}

/// The stored sample types a volume can have.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SampleType {
    /// Unsigned 8-bit.
    U8,
    /// Signed 16-bit (CT in Hounsfield units).
    I16,
    /// Unsigned 16-bit.
    U16,
    /// 32-bit float.
    F32,
}

impl SampleType {
    /// The conventional short name (`u8`, `i16`, `u16`, `f32`).
    pub fn name(self) -> &'static str {
        match self {
            SampleType::U8 => "u8",
            SampleType::I16 => "i16",
            SampleType::U16 => "u16",
            SampleType::F32 => "f32",
        }
    }
    /// Bytes per stored sample.
    pub fn size(self) -> usize {
        match self {
            SampleType::U8 => 1,
            SampleType::I16 | SampleType::U16 => 2,
            SampleType::F32 => 4,
        }
    }
}

impl Sample for u8 {
    const TYPE: SampleType = SampleType::U8;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
}
impl Sample for i16 {
    const TYPE: SampleType = SampleType::I16;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
}
impl Sample for u16 {
    const TYPE: SampleType = SampleType::U16;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        f32::from(self)
    }
}
impl Sample for f32 {
    const TYPE: SampleType = SampleType::F32;
    #[inline(always)]
    fn to_f32(self) -> f32 {
        self
    }
}
