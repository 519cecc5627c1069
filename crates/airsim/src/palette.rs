//! Segmentation colours: AirSim sends a Segmentation image as one RGB colour
//! per object. `skyfollow serve` paints object id `i` with [`color`]; the
//! client backend maps colours back to ids with [`id_of`].
//!
//! The palette is skyfollow's own (AirSim's table ships with Unreal assets):
//! red is the id itself, green and blue spread it so neighbouring ids look
//! different. Colours of a real AirSim server that are not in the palette map
//! to id 0 (background).

/// The colour of segmentation id `id` (0 is black).
pub fn color(id: u8) -> [u8; 3] {
    [id, id.wrapping_mul(73), id.wrapping_mul(151)]
}

/// The id painted with `rgb`, 0 if none is.
pub fn id_of(rgb: [u8; 3]) -> u8 {
    if color(rgb[0]) == rgb {
        rgb[0]
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn colours_are_distinct_and_invertible() {
        let mut seen = std::collections::HashSet::new();
        for id in 0..=255u8 {
            assert!(seen.insert(super::color(id)));
            assert_eq!(super::id_of(super::color(id)), id);
        }
        assert_eq!(super::id_of([10, 10, 10]), 0);
    }
}
