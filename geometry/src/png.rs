//! PNG bytes for crops, masks, frames and 16-bit depth (millimetres).

use std::io::Cursor;

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ImageBuffer, ImageEncoder, Pixel, PixelWithColorType};

/// Encodes any 8- or 16-bit image as PNG; fast compression, since zstd Parquet compresses the column again.
pub fn encode<P>(img: &ImageBuffer<P, Vec<P::Subpixel>>) -> Result<Vec<u8>, image::ImageError>
where
    P: Pixel + PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
{
    use image::EncodableLayout;
    let mut out = Vec::new();
    PngEncoder::new_with_quality(Cursor::new(&mut out), CompressionType::Fast, FilterType::Adaptive).write_image(
        img.as_raw().as_bytes(),
        img.width(),
        img.height(),
        P::COLOR_TYPE,
    )?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::ImageBuffer;
    use image::{GrayImage, Luma, RgbImage};
    type DepthMm = ImageBuffer<Luma<u16>, Vec<u16>>;

    #[test]
    fn round_trips_rgb_gray_and_16_bit_depth() {
        let rgb = RgbImage::from_fn(7, 5, |x, y| image::Rgb([x as u8, y as u8, 9]));
        let back = image::load_from_memory(&encode(&rgb).unwrap()).unwrap().to_rgb8();
        assert_eq!(back, rgb);
        let g = GrayImage::from_fn(3, 4, |x, _| Luma([x as u8 * 100]));
        assert_eq!(image::load_from_memory(&encode(&g).unwrap()).unwrap().to_luma8(), g);
        let d = DepthMm::from_fn(6, 2, |x, y| Luma([1000 + 513 * x as u16 + y as u16]));
        let bytes = encode(&d).unwrap();
        assert!(bytes.starts_with(&raap_schemas::PNG_SIGNATURE));
        assert_eq!(image::load_from_memory(&bytes).unwrap().to_luma16(), d);
    }
}
