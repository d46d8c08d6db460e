use crate::Error;

/// A row-major image buffer, row 0 at the top.
#[derive(Debug, Clone, PartialEq)]
pub struct Image<T> {
    width: u32,
    height: u32,
    data: Vec<T>,
}

impl<T: Clone> Image<T> {
    /// An image filled with `fill`.
    pub fn new(width: u32, height: u32, fill: T) -> Self {
        let n = width as usize * height as usize;
        Image {
            width,
            height,
            data: vec![fill; n],
        }
    }
}

impl<T> Image<T> {
    /// Wraps row-major `data` of `width * height` pixels.
    pub fn from_vec(width: u32, height: u32, data: Vec<T>) -> Result<Self, Error> {
        if data.len() != width as usize * height as usize {
            return Err(Error::Camera {
                field: "size",
                value: format!("{width}x{height} does not match {} pixels", data.len()),
            });
        }
        Ok(Image {
            width,
            height,
            data,
        })
    }
    /// Width in pixels.
    #[inline]
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Height in pixels.
    #[inline]
    pub fn height(&self) -> u32 {
        self.height
    }
    /// The pixels, row-major.
    #[inline]
    pub fn pixels(&self) -> &[T] {
        &self.data
    }
    /// The pixels, row-major, mutable.
    #[inline]
    pub fn pixels_mut(&mut self) -> &mut [T] {
        &mut self.data
    }
    /// The pixel at column `x`, row `y`.
    #[inline]
    pub fn get(&self, x: u32, y: u32) -> &T {
        &self.data[y as usize * self.width as usize + x as usize]
    }
    /// The pixel at column `x`, row `y`, mutable.
    #[inline]
    pub fn get_mut(&mut self, x: u32, y: u32) -> &mut T {
        &mut self.data[y as usize * self.width as usize + x as usize]
    }
    /// Maps every pixel.
    pub fn map<U>(&self, f: impl FnMut(&T) -> U) -> Image<U> {
        Image {
            width: self.width,
            height: self.height,
            data: self.data.iter().map(f).collect(),
        }
    }
    /// Consumes the image, returning its pixels.
    pub fn into_vec(self) -> Vec<T> {
        self.data
    }
}
