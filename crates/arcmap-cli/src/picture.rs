//! Pictures of grids and maps (PNG); vote grids are read back from PNG by
//! [`arcmap_cli::votes_png`].
//!
//! Grids have row 0 at the bottom (y up, DESIGN.md); every picture is flipped
//! so that up is up: picture row 0 is the grid's top row. Maps are drawn as
//! the thesis's figures draw them: dark cells on white
//! (`colormap(gray(255)); image(255-255*map)` in `wall_foll_map`).
//!
//! The functions build in-memory images ([`image::ImageBuffer`]) and encode
//! them ([`encode_png`]); the commands write the bytes as part of an output
//! set ([`crate::output::OutputSet`]). `arcmap reproduce` uses the same
//! functions, so the pictures of both commands are identical.

use anyhow::Context;
use arcmap_core::{GridSpec, Map, Occupancy, Point2, ProcessedMap, VoteGrid};
use image::{GrayImage, ImageBuffer, Luma, Rgb, RgbImage};

/// A 16-bit grayscale picture.
pub type Gray16Image = ImageBuffer<Luma<u16>, Vec<u16>>;

use arcmap_cli::votes_png::picture_row;

/// The raw arc map as 16-bit grayscale: pixel value = votes, upright. Reading
/// it back with [`votes_from_png`] gives the same grid (a lossless round
/// trip), so arc maps can be exchanged with other tools.
pub fn votes_picture(votes: &VoteGrid) -> Gray16Image {
    upright(&votes.spec(), |row, line| {
        line.copy_from_slice(grid_row(votes.votes(), &votes.spec(), row))
    })
}

/// A readable 8-bit view of the arc map, as the thesis displays its integer
/// arc maps (`scale=255/max(max(base)); image(255-scale*base)`, Figure 4.3):
/// `255 - round(255 v / max)`, so the most-voted cells are black, unvoted
/// ones white and the shades are linear in votes. An all-zero grid is white.
pub fn votes_view(votes: &VoteGrid) -> GrayImage {
    let spec = votes.spec();
    let max = votes.votes().iter().copied().max().unwrap_or(0);
    upright(&spec, |row, line| {
        for (shade, &v) in line.iter_mut().zip(grid_row(votes.votes(), &spec, row)) {
            *shade = if max == 0 {
                255
            } else {
                255 - ((255 * u32::from(v) + u32::from(max) / 2) / u32::from(max)) as u8
            };
        }
    })
}

/// The darkness of a map value: 0 (white) to 255 (black); binary maps give
/// 0 or 255, BU's probabilities `p` give `round(255 p)`.
#[inline]
fn darkness(value: f32) -> u8 {
    if value.is_nan() {
        return 0;
    }
    // `round` without libm's `roundf` (a call per pixel on x86-64's
    // baseline): the f32 plus a half is exact in f64, and its floor (the
    // cast of a non-negative number) is the rounding half away from zero.
    (f64::from(255.0 * value.clamp(0.0, 1.0)) + 0.5) as u8
}

/// A processed map, upright: `255 - 255 v`, i.e. occupied cells of binary
/// maps black on white, BU's occupancy probabilities as grays. Either kind
/// of map ([`arcmap_core::BinaryMap`] or `Map<f32>`) is drawn the same way,
/// through its values as `f32`.
pub fn map_picture<T: Occupancy>(map: &Map<T>) -> GrayImage {
    let spec = map.spec();
    upright(&spec, |row, line| {
        for (shade, v) in line.iter_mut().zip(grid_row(map.values(), &spec, row)) {
            *shade = 255 - darkness(v.as_f32());
        }
    })
}

/// [`map_picture`] of a processor's output, whichever kind it is.
pub fn processed_picture(map: &ProcessedMap) -> GrayImage {
    match map {
        ProcessedMap::Binary(m) => map_picture(m),
        ProcessedMap::Graded(m) => map_picture(m),
    }
}

/// Colour of the true walls in overlays (light blue-gray).
pub const TRUTH_COLOUR: [u8; 3] = [170, 200, 230];
/// Colour of map cells in overlays (near black, slightly blue).
pub const MAP_COLOUR: [u8; 3] = [10, 10, 40];
/// Colour of the measurement positions in overlays (red).
pub const POSE_COLOUR: [u8; 3] = [220, 30, 30];

/// The map over the true walls, with the measurement positions marked.
///
/// Background white; cells of `truth` (e.g. [`arcmap_core::World::truth_raster`]
/// on the map's grid) in [`TRUTH_COLOUR`]; map cells on top, blended towards
/// [`MAP_COLOUR`] by their value (binary maps: fully); each position in
/// `poses` a small cross (5 pixels across) in [`POSE_COLOUR`], drawn last so
/// that it stays visible. Positions off the grid are skipped.
pub fn overlay_picture<T: Occupancy>(
    map: &Map<T>,
    truth: Option<&[bool]>,
    poses: &[Point2],
) -> RgbImage {
    let spec = map.spec();
    let mut img: RgbImage = upright(&spec, |row, line| {
        let values = grid_row(map.values(), &spec, row);
        // The rest of the truth raster from this row on (a raster shorter
        // than the grid leaves the rest white).
        let truth = truth.and_then(|t| t.get(row * spec.width..)).unwrap_or(&[]);
        for (x, (pixel, v)) in line.chunks_exact_mut(3).zip(values).enumerate() {
            let base = if truth.get(x) == Some(&true) {
                TRUTH_COLOUR
            } else {
                [255, 255, 255]
            };
            let a = u16::from(darkness(v.as_f32()));
            if a == 0 {
                // What the blend gives: (255 b + 127) / 255 = b. Most
                // cells are empty.
                pixel.copy_from_slice(&base);
                continue;
            }
            let mix =
                |b: u8, m: u8| ((u16::from(b) * (255 - a) + u16::from(m) * a + 127) / 255) as u8;
            for ((out, b), m) in pixel.iter_mut().zip(base).zip(MAP_COLOUR) {
                *out = mix(b, m);
            }
        }
    });
    for p in poses {
        mark_cross(&mut img, &spec, p);
    }
    img
}

/// [`overlay_picture`] of a processor's output, whichever kind it is.
pub fn processed_overlay(map: &ProcessedMap, truth: Option<&[bool]>, poses: &[Point2]) -> RgbImage {
    match map {
        ProcessedMap::Binary(m) => overlay_picture(m, truth, poses),
        ProcessedMap::Graded(m) => overlay_picture(m, truth, poses),
    }
}

/// Grid row `row` of `values` (one per cell of `spec`, row-major).
fn grid_row<'a, T>(values: &'a [T], spec: &GridSpec, row: usize) -> &'a [T] {
    &values[row * spec.width..(row + 1) * spec.width]
}

/// A picture of `spec`'s grid, upright: `draw(row, line)` fills the
/// picture line of grid row `row` (a pixel's subpixels one after the
/// other). Lines are drawn in parallel, whole slices at a time (a closure
/// per pixel with its index arithmetic was a tenth of a run's
/// instructions at 80 k echoes).
fn upright<P>(
    spec: &GridSpec,
    draw: impl Fn(usize, &mut [P::Subpixel]) + Sync,
) -> ImageBuffer<P, Vec<P::Subpixel>>
where
    P: image::Pixel,
    P::Subpixel: Send,
{
    use rayon::prelude::*;
    let line = spec.width * usize::from(P::CHANNEL_COUNT);
    let mut raw = vec![<P::Subpixel as image::Primitive>::DEFAULT_MIN_VALUE; line * spec.height];
    raw.par_chunks_mut(line.max(1))
        .enumerate()
        .for_each(|(y, out)| draw(picture_row(spec.height, y), out));
    ImageBuffer::from_raw(spec.width as u32, spec.height as u32, raw)
        .expect("a buffer of the picture's size")
}

/// Draws a cross of arm 2 pixels at world point `p`.
fn mark_cross(img: &mut RgbImage, spec: &GridSpec, p: &Point2) {
    let Some((col, row)) = spec.cell_of(p) else {
        return;
    };
    let (cx, cy) = (col as i64, picture_row(spec.height, row) as i64);
    for d in -2i64..=2 {
        for (x, y) in [(cx + d, cy), (cx, cy + d)] {
            if x >= 0 && y >= 0 && (x as usize) < spec.width && (y as usize) < spec.height {
                img.put_pixel(x as u32, y as u32, Rgb(POSE_COLOUR));
            }
        }
    }
}

// The reader lives in the library target, so that the fuzz targets and the
// mutation test reach the same code as `process --votes`.
pub use arcmap_cli::votes_png::votes_from_png;

/// Encodes any picture as PNG bytes.
pub fn encode_png<P, C>(img: &ImageBuffer<P, C>) -> anyhow::Result<Vec<u8>>
where
    P: image::PixelWithColorType,
    [P::Subpixel]: image::EncodableLayout,
    C: std::ops::Deref<Target = [P::Subpixel]>,
{
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .context("cannot encode PNG")?;
    Ok(out.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;
    use arcmap_cli::votes_png::PictureError;
    use arcmap_core::BinaryMap;

    #[test]
    fn darkness_rounds_as_f32_round() {
        let want = |v: f32| (255.0 * v.clamp(0.0, 1.0)).round() as u8;
        // Every f32 whose 255 v lies within 2^12 steps of a half-way point,
        // and a stride through all the others in [0, 1].
        for k in 0..=255u32 {
            let mut v = (k as f32 + 0.5) / 255.0;
            for _ in 0..4096 {
                v = v.next_down();
            }
            for _ in 0..8192 {
                assert_eq!(darkness(v), want(v), "{v:e}");
                v = v.next_up();
            }
        }
        for bits in (0..=1f32.to_bits()).step_by(997) {
            let v = f32::from_bits(bits);
            assert_eq!(darkness(v), want(v), "{v:e}");
        }
        for v in [
            -1.0,
            -0.0,
            2.0,
            f32::INFINITY,
            f32::NEG_INFINITY,
            0.5 / 255.0,
        ] {
            assert_eq!(darkness(v), want(v), "{v:e}");
        }
        assert_eq!(darkness(f32::NAN), 0);
    }

    fn grid(w: usize, h: usize) -> GridSpec {
        GridSpec::new(Point2::new(0.0, 0.0), 0.01, w, h).unwrap()
    }

    #[test]
    fn votes_round_trip_through_png() {
        let spec = grid(7, 5);
        let votes = VoteGrid::from_votes(spec, (0..35u16).map(|v| v * 1000).collect()).unwrap();
        let png = encode_png(&votes_picture(&votes)).unwrap();
        let back = votes_from_png(&png, 0.01).unwrap();
        assert_eq!(back, votes);
    }

    #[test]
    fn pictures_are_upright() {
        // One occupied cell in the grid's top-left corner (row h-1, col 0).
        let spec = grid(4, 3);
        let mut map = BinaryMap::empty(spec);
        map.values_mut()[spec.index(0, 2)] = 1;
        let img = map_picture(&map);
        assert_eq!(img.get_pixel(0, 0)[0], 0, "black at the picture's top-left");
        assert_eq!(img.get_pixel(0, 2)[0], 255);
        assert_eq!(img.pixels().filter(|p| p[0] == 0).count(), 1);
    }

    #[test]
    fn view_is_darkest_at_the_maximum() {
        let spec = grid(3, 1);
        let votes = VoteGrid::from_votes(spec, vec![0, 2, 4]).unwrap();
        let v = votes_view(&votes);
        let shades: Vec<u8> = v.pixels().map(|p| p[0]).collect();
        assert_eq!(shades, vec![255, 127, 0]);
    }

    #[test]
    fn bu_probabilities_are_grays() {
        let spec = grid(3, 1);
        let map = Map::from_values(spec, vec![0.0f32, 0.5, 1.0]).unwrap();
        let shades: Vec<u8> = map_picture(&map).pixels().map(|p| p[0]).collect();
        assert_eq!(shades, vec![255, 127, 0]);
    }

    #[test]
    fn overlay_layers_truth_map_and_poses() {
        let spec = grid(10, 10);
        let mut map = BinaryMap::empty(spec);
        map.values_mut()[spec.index(9, 0)] = 1;
        let mut truth = vec![false; spec.len()];
        truth[spec.index(0, 0)] = true;
        let img = overlay_picture(&map, Some(&truth), &[Point2::new(0.055, 0.055)]);
        assert_eq!(img.get_pixel(0, 9).0, TRUTH_COLOUR);
        assert_eq!(img.get_pixel(9, 9).0, MAP_COLOUR);
        // Cell (5, 5) is picture (5, 4).
        assert_eq!(img.get_pixel(5, 4).0, POSE_COLOUR);
        assert_eq!(img.get_pixel(7, 4).0, POSE_COLOUR);
        assert_eq!(img.get_pixel(8, 4).0, [255, 255, 255]);
    }

    #[test]
    fn pictures_are_their_pixel_by_pixel_definitions() {
        // The line-at-a-time drawing against each picture's rule written
        // pixel by pixel, on an odd-sized grid with every kind of value
        // (empty, full, grays, NaN, out of [0, 1]) and a truth raster that
        // ends inside a row.
        let spec = grid(37, 23);
        let mut state = 7u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as u32
        };
        let values: Vec<f32> = (0..spec.len())
            .map(|_| match next() % 6 {
                0 | 1 => 0.0,
                2 => 1.0,
                3 => (next() % 1000) as f32 / 999.0,
                4 => f32::NAN,
                _ => (next() % 3) as f32 - 1.0,
            })
            .collect();
        let map = Map::from_values(spec, values.clone()).unwrap();
        let votes =
            VoteGrid::from_votes(spec, (0..spec.len()).map(|_| (next() % 9) as u16).collect())
                .unwrap();
        let truth: Vec<bool> = (0..spec.len() - 11).map(|_| next() % 4 == 0).collect();
        let max = u32::from(*votes.votes().iter().max().unwrap());
        let (w, h) = (spec.width as u32, spec.height as u32);
        let at = |x: u32, y: u32| spec.index(x as usize, picture_row(spec.height, y as usize));
        let gray = map_picture(&map);
        let view = votes_view(&votes);
        let raw = votes_picture(&votes);
        let overlay = overlay_picture(&map, Some(&truth), &[]);
        for y in 0..h {
            for x in 0..w {
                let i = at(x, y);
                assert_eq!(gray.get_pixel(x, y)[0], 255 - darkness(values[i]));
                assert_eq!(raw.get_pixel(x, y)[0], votes.votes()[i]);
                let v = u32::from(votes.votes()[i]);
                assert_eq!(
                    u32::from(view.get_pixel(x, y)[0]),
                    255 - (255 * v + max / 2) / max
                );
                let base = if truth.get(i) == Some(&true) {
                    TRUTH_COLOUR
                } else {
                    [255, 255, 255]
                };
                let a = u16::from(darkness(values[i]));
                let mix = |b: u8, m: u8| {
                    ((u16::from(b) * (255 - a) + u16::from(m) * a + 127) / 255) as u8
                };
                let want = [0, 1, 2].map(|k| mix(base[k], MAP_COLOUR[k]));
                assert_eq!(overlay.get_pixel(x, y).0, want, "({x}, {y})");
            }
        }
    }

    #[test]
    fn colour_pictures_are_refused() {
        let img = RgbImage::new(2, 2);
        let png = encode_png(&img).unwrap();
        assert!(matches!(
            votes_from_png(&png, 0.01),
            Err(PictureError::NotGray(_))
        ));
        assert!(matches!(
            votes_from_png(b"not a png", 0.01),
            Err(PictureError::Decode(_))
        ));
    }
}
