//! Label colour schemes of the viewer: the default colour-blind-safe palette (chosen by
//! scripts/choose_palette.py) and the label table's own colours (the overlay colours the
//! -colmap methods classify). Unlabelled points draw in a visible neutral grey in both.

use super::{LabelId, LabelTable, UNLABELED};

/// The grey unlabelled points draw in (visible on the dark view, far from every label colour).
pub const UNLABELLED_GREY: [u8; 3] = [150, 150, 150];

/// The colour-blind-safe colours of the built-in object labels, by name. Chosen by
/// `scripts/choose_palette.py`: the smallest CIEDE2000 difference between any two of them, the
/// unlabelled grey, the background label's light neutral and the dark view is 14.4 in normal
/// vision and in simulated protanopia, deuteranopia and tritanopia.
pub const COLOUR_BLIND_SAFE: [(&str, [u8; 3]); 11] = [
    ("bed", [225, 0, 90]),
    ("shelf", [75, 90, 0]),
    ("table", [150, 255, 30]),
    ("chair", [0, 90, 255]),
    ("cabinet", [255, 165, 135]),
    ("lamp", [240, 195, 255]),
    ("screen", [150, 150, 255]),
    ("cloth", [135, 45, 135]),
    ("painting", [60, 180, 0]),
    ("clock", [150, 105, 150]),
    ("rug", [0, 120, 90]),
];

/// The background label's colour in the colour-blind-safe scheme: a light neutral, so the walls
/// and floor that fill most of a room recede and the objects stand out.
pub const COLOUR_BLIND_SAFE_BACKGROUND: [u8; 3] = [222, 222, 222];

/// How the viewer colours labels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum ColourScheme {
    /// Colours that stay distinct for colour-vision deficiencies (labels the palette does not
    /// name keep their table colour).
    #[default]
    ColourBlindSafe,
    /// The label table's colours: the saturated hues the overlays are painted with.
    LabelTable,
}

impl ColourScheme {
    /// Both schemes, in menu order.
    pub const ALL: [ColourScheme; 2] = [ColourScheme::ColourBlindSafe, ColourScheme::LabelTable];

    /// The scheme's name in menus.
    pub fn name(self) -> &'static str {
        match self {
            ColourScheme::ColourBlindSafe => "colour-blind safe",
            ColourScheme::LabelTable => "label table (overlay colours)",
        }
    }

    /// The colour label `id` of `table` draws in.
    pub fn color(self, table: &LabelTable, id: LabelId) -> [u8; 3] {
        if id == UNLABELED {
            return UNLABELLED_GREY;
        }
        match self {
            ColourScheme::LabelTable => table.color(id),
            ColourScheme::ColourBlindSafe => {
                if table.background() == Some(id) {
                    return COLOUR_BLIND_SAFE_BACKGROUND;
                }
                let name = table.label(id).map(|l| l.name.as_str());
                COLOUR_BLIND_SAFE
                    .iter()
                    .find(|(n, _)| Some(*n) == name)
                    .map_or_else(|| table.color(id), |&(_, c)| c)
            }
        }
    }

    /// Every id's colour from 0 to the table's largest id (index = id).
    pub fn colors(self, table: &LabelTable) -> Vec<[u8; 3]> {
        (0..=table.max_id())
            .map(|id| self.color(table, id))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Machado, Oliveira and Fernandes 2009, severity 1, on linear sRGB (as the script).
    const SIMULATIONS: [[[f64; 3]; 3]; 3] = [
        [
            [0.152286, 1.052583, -0.204868],
            [0.114503, 0.786281, 0.099216],
            [-0.003882, -0.048116, 1.051998],
        ],
        [
            [0.367322, 0.860646, -0.227968],
            [0.280085, 0.672501, 0.047413],
            [-0.011820, 0.042940, 0.968881],
        ],
        [
            [1.255528, -0.076749, -0.178779],
            [-0.078411, 0.930809, 0.147602],
            [0.004733, 0.691367, 0.303900],
        ],
    ];

    fn linear(c: [u8; 3]) -> [f64; 3] {
        c.map(|v| {
            let v = f64::from(v) / 255.0;
            if v <= 0.04045 {
                v / 12.92
            } else {
                ((v + 0.055) / 1.055).powf(2.4)
            }
        })
    }

    fn lab(l: [f64; 3]) -> [f64; 3] {
        let x = (0.4124564 * l[0] + 0.3575761 * l[1] + 0.1804375 * l[2]) / 0.95047;
        let y = 0.2126729 * l[0] + 0.7151522 * l[1] + 0.0721750 * l[2];
        let z = (0.0193339 * l[0] + 0.1191920 * l[1] + 0.9503041 * l[2]) / 1.08883;
        let f = |t: f64| {
            if t > (6.0f64 / 29.0).powi(3) {
                t.cbrt()
            } else {
                t / (3.0 * (6.0f64 / 29.0).powi(2)) + 4.0 / 29.0
            }
        };
        let (fx, fy, fz) = (f(x), f(y), f(z));
        [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
    }

    /// CIEDE2000 (Sharma, Wu and Dalal 2005).
    fn de2000(a: [f64; 3], b: [f64; 3]) -> f64 {
        let (c1, c2) = (a[1].hypot(a[2]), b[1].hypot(b[2]));
        let cm = (c1 + c2) / 2.0;
        let g = 0.5 * (1.0 - (cm.powi(7) / (cm.powi(7) + 25f64.powi(7))).sqrt());
        let (a1, a2) = ((1.0 + g) * a[1], (1.0 + g) * b[1]);
        let (c1p, c2p) = (a1.hypot(a[2]), a2.hypot(b[2]));
        let hue = |bb: f64, aa: f64| bb.atan2(aa).to_degrees().rem_euclid(360.0);
        let (h1, h2) = (hue(a[2], a1), hue(b[2], a2));
        let dl = b[0] - a[0];
        let dc = c2p - c1p;
        let mut dh = h2 - h1;
        if c1p * c2p == 0.0 {
            dh = 0.0;
        } else if dh > 180.0 {
            dh -= 360.0;
        } else if dh < -180.0 {
            dh += 360.0;
        }
        let dhh = 2.0 * (c1p * c2p).sqrt() * (dh / 2.0).to_radians().sin();
        let lm = (a[0] + b[0]) / 2.0;
        let cmp = (c1p + c2p) / 2.0;
        let hm = if c1p * c2p == 0.0 {
            h1 + h2
        } else if (h1 - h2).abs() > 180.0 {
            if h1 + h2 < 360.0 {
                (h1 + h2 + 360.0) / 2.0
            } else {
                (h1 + h2 - 360.0) / 2.0
            }
        } else {
            (h1 + h2) / 2.0
        };
        let cos = |d: f64| d.to_radians().cos();
        let t = 1.0 - 0.17 * cos(hm - 30.0) + 0.24 * cos(2.0 * hm) + 0.32 * cos(3.0 * hm + 6.0)
            - 0.20 * cos(4.0 * hm - 63.0);
        let theta = 30.0 * (-((hm - 275.0) / 25.0).powi(2)).exp();
        let rc = 2.0 * (cmp.powi(7) / (cmp.powi(7) + 25f64.powi(7))).sqrt();
        let sl = 1.0 + 0.015 * (lm - 50.0).powi(2) / (20.0 + (lm - 50.0).powi(2)).sqrt();
        let sc = 1.0 + 0.045 * cmp;
        let sh = 1.0 + 0.015 * cmp * t;
        let rt = -(2.0 * theta).to_radians().sin() * rc;
        ((dl / sl).powi(2) + (dc / sc).powi(2) + (dhh / sh).powi(2) + rt * (dc / sc) * (dhh / sh))
            .sqrt()
    }

    /// Lab in normal vision and the three simulated deficiencies.
    fn views(c: [u8; 3]) -> [[f64; 3]; 4] {
        let l = linear(c);
        let sim = |m: &[[f64; 3]; 3]| {
            m.map(|row| (row[0] * l[0] + row[1] * l[1] + row[2] * l[2]).clamp(0.0, 1.0))
        };
        [
            lab(l),
            lab(sim(&SIMULATIONS[0])),
            lab(sim(&SIMULATIONS[1])),
            lab(sim(&SIMULATIONS[2])),
        ]
    }

    #[test]
    fn de2000_matches_sharmas_published_pairs() {
        // Sharma et al. 2005, table 1, pairs 1 and 17.
        let d = de2000([50.0, 2.6772, -79.7751], [50.0, 0.0, -82.7485]);
        assert!((d - 2.0425).abs() < 1e-3, "{d}");
        let d = de2000([50.0, 2.5, 0.0], [73.0, 25.0, -18.0]);
        assert!((d - 27.1492).abs() < 1e-3, "{d}");
    }

    #[test]
    fn accessible_palette_stays_distinct_for_colour_blind_viewers() {
        let table = LabelTable::builtin();
        let scheme = ColourScheme::ColourBlindSafe;
        let mut colours: Vec<(String, [u8; 3])> = table
            .labels()
            .iter()
            .map(|l| (l.name.clone(), scheme.color(&table, l.id)))
            .collect();
        colours.push(("dark view".into(), [15, 15, 20]));
        assert_eq!(
            colours.len(),
            14,
            "unlabelled, 11 objects, background, view"
        );
        let mut smallest = f64::INFINITY;
        for (i, (na, a)) in colours.iter().enumerate() {
            for (nb, b) in &colours[i + 1..] {
                let (va, vb) = (views(*a), views(*b));
                let d = (0..4)
                    .map(|k| de2000(va[k], vb[k]))
                    .fold(f64::INFINITY, f64::min);
                assert!(d > 14.0, "{na} and {nb}: CIEDE2000 {d:.2} in some vision");
                smallest = smallest.min(d);
            }
        }
        // scripts/choose_palette.py reports 14.36 (the grey and the view background, fixed
        // colours both, differ by far more).
        assert!((smallest - 14.36).abs() < 0.05, "{smallest}");
    }

    #[test]
    fn unlabelled_is_grey_in_every_scheme_and_the_table_scheme_keeps_table_colours() {
        let table = LabelTable::builtin();
        for scheme in ColourScheme::ALL {
            assert_eq!(scheme.color(&table, UNLABELED), UNLABELLED_GREY);
            assert_eq!(scheme.colors(&table).len(), table.max_id() as usize + 1);
        }
        for l in table.labels().iter().filter(|l| l.id != UNLABELED) {
            assert_eq!(ColourScheme::LabelTable.color(&table, l.id), l.color);
        }
        // shelf and painting, nearly the same green in the table, are far apart here
        let safe = ColourScheme::ColourBlindSafe;
        assert_ne!(safe.color(&table, 2), safe.color(&table, 9));
    }
}
