//! The GIF's global palette: up to 255 colours picked from sample frames.

use image::RgbImage;
use std::collections::HashMap;

/// Index of the transparent entry: "as in the previous frame".
pub(super) const TRANSPARENT: u8 = 255;

/// Up to 255 colours (index 255 is transparent). Exact when the samples
/// have that few colours, else NeuQuant's; colours not in the table map to
/// the nearest entry, cached.
pub(super) struct Palette {
    colours: Vec<[u8; 3]>,
    quant: Option<color_quant::NeuQuant>,
    cache: HashMap<[u8; 3], u8>,
}

impl Palette {
    pub(super) fn from_samples(samples: &[RgbImage]) -> Self {
        let mut cache: HashMap<[u8; 3], u8> = HashMap::new();
        let mut colours = Vec::new();
        'count: for s in samples {
            for p in s.pixels() {
                if let std::collections::hash_map::Entry::Vacant(e) = cache.entry(p.0) {
                    if colours.len() == TRANSPARENT as usize {
                        colours.clear();
                        break 'count;
                    }
                    e.insert(colours.len() as u8);
                    colours.push(p.0);
                }
            }
        }
        if !colours.is_empty() {
            return Self {
                colours,
                quant: None,
                cache,
            };
        }
        let rgba: Vec<u8> = samples
            .iter()
            .flat_map(|s| s.pixels().flat_map(|p| [p.0[0], p.0[1], p.0[2], 255]))
            .collect();
        let q = color_quant::NeuQuant::new(10, TRANSPARENT as usize, &rgba);
        let colours = q
            .color_map_rgb()
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        Self {
            colours,
            quant: Some(q),
            cache: HashMap::new(),
        }
    }

    /// The 256-entry RGB table the GIF header carries.
    pub(super) fn table(&self) -> Vec<u8> {
        let mut t: Vec<u8> = self.colours.iter().flatten().copied().collect();
        t.resize(256 * 3, 0);
        t
    }

    pub(super) fn index(&mut self, c: [u8; 3]) -> u8 {
        if let Some(&i) = self.cache.get(&c) {
            return i;
        }
        let i = match &self.quant {
            Some(q) => q.index_of(&[c[0], c[1], c[2], 255]) as u8,
            None => {
                let d = |p: &[u8; 3]| {
                    (0..3)
                        .map(|k| (p[k] as i32 - c[k] as i32).pow(2))
                        .sum::<i32>()
                };
                (0..self.colours.len())
                    .min_by_key(|&i| d(&self.colours[i]))
                    .unwrap_or(0) as u8
            }
        };
        self.cache.insert(c, i);
        i
    }
}
