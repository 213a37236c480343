//! Screen-space selection for one view: points are projected once per view into a
//! `ProjectedView` (screen position, depth, a CPU depth buffer for "visible only", and a bucket
//! grid over the screen), then brush dabs, rectangles and lasso / polygon shapes only visit the
//! buckets they cover. No drawing here; the viewer draws the outlines.
//!
//! Conventions: `view_proj` maps world points to clip space with NDC y up. With
//! `DepthRange::ZeroToOne` (the default; wgpu / D3D: glam 0.34's
//! `camera::rh::proj::directx::perspective`, formerly `Mat4::perspective_rh`) points are kept
//! when `0 <= z_ndc <= 1`; with `DepthRange::MinusOneToOne` (OpenGL:
//! `camera::rh::proj::opengl::perspective`) when `-1 <= z_ndc <= 1`. Always `w > 0` and `-1 <= x_ndc, y_ndc <= 1`. Screen pixels have the
//! origin at the top-left corner, x right, y down: `sx = (x_ndc + 1) / 2 * width`,
//! `sy = (1 - y_ndc) / 2 * height`. The depth used for occlusion is the clip `w` (view-space
//! distance along the view axis) for perspective projections, and `z_ndc` for orthographic
//! ones (whose clip `w` is constant).

use glam::{Mat4, Vec2, Vec4};

/// Clip-space depth range of the projection matrix.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum DepthRange {
    /// 0..1 (wgpu, D3D; glam `camera::rh::proj::directx`).
    #[default]
    ZeroToOne,
    /// -1..1 (OpenGL; glam `camera::rh::proj::opengl`).
    MinusOneToOne,
}

/// How a view is projected and how "visible only" decides visibility.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProjectionOptions {
    pub depth_range: DepthRange,
    /// Side of the square each point covers in the depth buffer, in viewport pixels.
    pub point_size_px: f32,
    /// Depth-buffer resolution relative to the viewport (1.0 = one depth pixel per screen pixel;
    /// 0.5 = half resolution, fewer holes between sparse points).
    pub depth_buffer_scale: f32,
    /// A point is visible when `depth <= nearest * (1 + relative) + absolute`, `nearest` being
    /// the depth buffer at the point's own depth pixel.
    pub depth_tolerance_relative: f32,
    pub depth_tolerance_absolute: f32,
    /// Side of a screen bucket of the selection index, in pixels.
    pub bucket_px: u32,
}

impl Default for ProjectionOptions {
    fn default() -> Self {
        ProjectionOptions {
            depth_range: DepthRange::ZeroToOne,
            point_size_px: 3.0,
            depth_buffer_scale: 1.0,
            depth_tolerance_relative: 0.02,
            depth_tolerance_absolute: 0.0,
            bucket_px: 16,
        }
    }
}

impl ProjectionOptions {
    /// Depth-buffer size for a viewport.
    pub fn depth_buffer_size(&self, viewport: [u32; 2]) -> [u32; 2] {
        let s = self.depth_buffer_scale.max(1e-3);
        [
            ((viewport[0] as f32 * s).ceil() as u32).max(1),
            ((viewport[1] as f32 * s).ceil() as u32).max(1),
        ]
    }

    /// Side of the square a point covers in the depth buffer, in depth pixels (>= 1).
    pub fn splat_side(&self) -> u32 {
        ((self.point_size_px * self.depth_buffer_scale).round() as u32).max(1)
    }
}

/// Which points a shape selects.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum SelectMode {
    /// Only points on the nearest surface under the shape (depth-tested).
    #[default]
    VisibleOnly,
    /// Every projected point inside the shape's prism, occluded or not.
    Through,
}

/// A selection shape in screen pixels.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A circle (brush dab); points at distance <= radius are inside.
    Brush { centre: Vec2, radius: f32 },
    /// An axis-aligned rectangle between two corners (inclusive).
    Rect { a: Vec2, b: Vec2 },
    /// A closed polygon or lasso path, even-odd rule.
    Polygon(Vec<Vec2>),
}

impl Shape {
    /// Screen bounding box (min, max).
    fn bounds(&self) -> Option<(Vec2, Vec2)> {
        match self {
            Shape::Brush { centre, radius } => Some((
                *centre - Vec2::splat(*radius),
                *centre + Vec2::splat(*radius),
            )),
            Shape::Rect { a, b } => Some((a.min(*b), a.max(*b))),
            Shape::Polygon(v) if v.len() >= 3 => {
                let mut lo = Vec2::splat(f32::INFINITY);
                let mut hi = Vec2::splat(f32::NEG_INFINITY);
                for p in v {
                    lo = lo.min(*p);
                    hi = hi.max(*p);
                }
                Some((lo, hi))
            }
            Shape::Polygon(_) => None,
        }
    }
}

/// Even-odd point-in-polygon test (a point exactly on an edge may fall either way).
pub fn point_in_polygon(p: Vec2, polygon: &[Vec2]) -> bool {
    let mut inside = false;
    let n = polygon.len();
    let mut j = n.wrapping_sub(1);
    for i in 0..n {
        let (a, b) = (polygon[i], polygon[j]);
        if (a.y > p.y) != (b.y > p.y) && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x {
            inside = !inside;
        }
        j = i;
    }
    inside
}

/// Points projected for one view, bucketed over the screen, with their depth-test result.
#[derive(Debug, Clone)]
pub struct ProjectedView {
    viewport: [u32; 2],
    bucket_px: f32,
    cols: u32,
    rows: u32,
    /// Entries of bucket `b` are `bucket_start[b]..bucket_start[b + 1]`.
    bucket_start: Vec<u32>,
    xy: Vec<Vec2>,
    depth: Vec<f32>,
    index: Vec<u32>,
    front: Vec<bool>,
    depth_buffer: Vec<f32>,
    depth_buffer_size: [u32; 2],
}

struct Projected {
    index: u32,
    xy: Vec2,
    depth: f32,
}

impl ProjectedView {
    /// Project `positions` (skipping points whose `mask` entry is false, e.g. hidden labels)
    /// through `view_proj` into a `viewport` of `[width, height]` pixels.
    pub fn new(
        positions: &[[f32; 3]],
        mask: Option<&[bool]>,
        view_proj: Mat4,
        viewport: [u32; 2],
        options: &ProjectionOptions,
    ) -> Self {
        let [w, h] = [viewport[0].max(1), viewport[1].max(1)];
        let perspective = view_proj.row(3) != Vec4::new(0.0, 0.0, 0.0, 1.0);
        let z_min = match options.depth_range {
            DepthRange::ZeroToOne => 0.0,
            DepthRange::MinusOneToOne => -1.0,
        };
        let (wf, hf) = (w as f32, h as f32);
        let mut projected: Vec<Projected> = Vec::new();
        for (i, p) in positions.iter().enumerate() {
            if mask.is_some_and(|m| !m.get(i).copied().unwrap_or(false)) {
                continue;
            }
            let clip = view_proj * Vec4::new(p[0], p[1], p[2], 1.0);
            if clip.w <= 0.0 || !clip.w.is_finite() {
                continue;
            }
            let ndc = clip.truncate() / clip.w;
            if !(ndc.x.abs() <= 1.0 && ndc.y.abs() <= 1.0 && ndc.z >= z_min && ndc.z <= 1.0) {
                continue;
            }
            let xy = Vec2::new((ndc.x + 1.0) * 0.5 * wf, (1.0 - ndc.y) * 0.5 * hf);
            let depth = if perspective { clip.w } else { ndc.z };
            projected.push(Projected {
                index: i as u32,
                xy,
                depth,
            });
        }

        // CPU depth buffer: each point covers a square of `splat_side` depth pixels.
        let [bw, bh] = options.depth_buffer_size([w, h]);
        let scale = options.depth_buffer_scale.max(1e-3);
        let side = options.splat_side() as i64;
        let lo = (side - 1) / 2;
        let mut depth_buffer = vec![f32::INFINITY; bw as usize * bh as usize];
        let depth_pixel = |xy: Vec2| -> (i64, i64) {
            (
                ((xy.x * scale) as i64).min(bw as i64 - 1),
                ((xy.y * scale) as i64).min(bh as i64 - 1),
            )
        };
        for p in &projected {
            let (cx, cy) = depth_pixel(p.xy);
            let (x0, y0) = ((cx - lo).max(0), (cy - lo).max(0));
            let (x1, y1) = (
                (cx - lo + side - 1).min(bw as i64 - 1),
                (cy - lo + side - 1).min(bh as i64 - 1),
            );
            for y in y0..=y1 {
                let row =
                    &mut depth_buffer[(y as usize) * bw as usize..(y as usize + 1) * bw as usize];
                for d in &mut row[x0 as usize..=x1 as usize] {
                    if p.depth < *d {
                        *d = p.depth;
                    }
                }
            }
        }

        // Bucket the points (counting sort by bucket).
        let bucket_px = options.bucket_px.max(1);
        let cols = w.div_ceil(bucket_px);
        let rows = h.div_ceil(bucket_px);
        let bucket_of = |xy: Vec2| -> usize {
            let c = ((xy.x as u32) / bucket_px).min(cols - 1);
            let r = ((xy.y as u32) / bucket_px).min(rows - 1);
            (r * cols + c) as usize
        };
        let mut bucket_start = vec![0u32; (cols * rows) as usize + 1];
        for p in &projected {
            bucket_start[bucket_of(p.xy) + 1] += 1;
        }
        for b in 1..bucket_start.len() {
            bucket_start[b] += bucket_start[b - 1];
        }
        let n = projected.len();
        let mut fill = bucket_start.clone();
        let (mut xy, mut depth, mut index, mut front) = (
            vec![Vec2::ZERO; n],
            vec![0f32; n],
            vec![0u32; n],
            vec![false; n],
        );
        let (rel, abs) = (
            options.depth_tolerance_relative,
            options.depth_tolerance_absolute,
        );
        for p in &projected {
            let b = bucket_of(p.xy);
            let slot = fill[b] as usize;
            fill[b] += 1;
            let (cx, cy) = depth_pixel(p.xy);
            let nearest = depth_buffer[cy as usize * bw as usize + cx as usize];
            xy[slot] = p.xy;
            depth[slot] = p.depth;
            index[slot] = p.index;
            front[slot] = p.depth <= nearest * (1.0 + rel) + abs;
        }
        ProjectedView {
            viewport: [w, h],
            bucket_px: bucket_px as f32,
            cols,
            rows,
            bucket_start,
            xy,
            depth,
            index,
            front,
            depth_buffer,
            depth_buffer_size: [bw, bh],
        }
    }

    pub fn viewport(&self) -> [u32; 2] {
        self.viewport
    }

    /// Number of points that landed on screen.
    pub fn projected_count(&self) -> usize {
        self.index.len()
    }

    /// The CPU depth buffer (row-major, `f32::INFINITY` where empty) and its size.
    pub fn depth_buffer(&self) -> (&[f32], [u32; 2]) {
        (&self.depth_buffer, self.depth_buffer_size)
    }

    /// Bucket range (c0..=c1, r0..=r1) covering a screen box, or None when off screen.
    fn bucket_range(&self, lo: Vec2, hi: Vec2) -> Option<(u32, u32, u32, u32)> {
        let (wf, hf) = (self.viewport[0] as f32, self.viewport[1] as f32);
        if hi.x < 0.0 || hi.y < 0.0 || lo.x > wf || lo.y > hf || lo.x.is_nan() || hi.x.is_nan() {
            return None;
        }
        let cell = |v: f32, n: u32| ((v.max(0.0) / self.bucket_px) as u32).min(n - 1);
        Some((
            cell(lo.x, self.cols),
            cell(hi.x, self.cols),
            cell(lo.y, self.rows),
            cell(hi.y, self.rows),
        ))
    }

    /// Visit every candidate entry (slot) in the buckets overlapping `lo..hi`.
    fn for_each_in_box(&self, lo: Vec2, hi: Vec2, mode: SelectMode, mut visit: impl FnMut(usize)) {
        let Some((c0, c1, r0, r1)) = self.bucket_range(lo, hi) else {
            return;
        };
        for r in r0..=r1 {
            let start = self.bucket_start[(r * self.cols + c0) as usize] as usize;
            let end = self.bucket_start[(r * self.cols + c1) as usize + 1] as usize;
            for slot in start..end {
                if mode == SelectMode::VisibleOnly && !self.front[slot] {
                    continue;
                }
                visit(slot);
            }
        }
    }

    /// Indices of the points inside `shape` (each once, in bucket order).
    pub fn select(&self, shape: &Shape, mode: SelectMode) -> Vec<u32> {
        let mut out = Vec::new();
        self.select_into(shape, mode, &mut out);
        out
    }

    /// Append the indices of the points inside `shape` to `out`.
    pub fn select_into(&self, shape: &Shape, mode: SelectMode, out: &mut Vec<u32>) {
        let Some((lo, hi)) = shape.bounds() else {
            return;
        };
        match shape {
            Shape::Brush { centre, radius } => {
                let r2 = radius * radius;
                self.for_each_in_box(lo, hi, mode, |s| {
                    if (self.xy[s] - *centre).length_squared() <= r2 {
                        out.push(self.index[s]);
                    }
                });
            }
            Shape::Rect { .. } => {
                self.for_each_in_box(lo, hi, mode, |s| {
                    let p = self.xy[s];
                    if p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y {
                        out.push(self.index[s]);
                    }
                });
            }
            Shape::Polygon(vertices) => {
                // Per bucket row, test only the edges that cross the row's y range.
                let n = vertices.len();
                let edges: Vec<(Vec2, Vec2)> = (0..n)
                    .map(|i| (vertices[i], vertices[(i + n - 1) % n]))
                    .collect();
                let mut row_edges: Vec<(Vec2, Vec2)> = Vec::new();
                let Some((c0, c1, r0, r1)) = self.bucket_range(lo, hi) else {
                    return;
                };
                for r in r0..=r1 {
                    let y0 = r as f32 * self.bucket_px;
                    let y1 = if r + 1 == self.rows {
                        f32::INFINITY
                    } else {
                        (r + 1) as f32 * self.bucket_px
                    };
                    row_edges.clear();
                    row_edges.extend(
                        edges
                            .iter()
                            .filter(|(a, b)| a.y.min(b.y) <= y1 && a.y.max(b.y) >= y0),
                    );
                    let start = self.bucket_start[(r * self.cols + c0) as usize] as usize;
                    let end = self.bucket_start[(r * self.cols + c1) as usize + 1] as usize;
                    for s in start..end {
                        if mode == SelectMode::VisibleOnly && !self.front[s] {
                            continue;
                        }
                        let p = self.xy[s];
                        let mut inside = false;
                        for (a, b) in &row_edges {
                            if (a.y > p.y) != (b.y > p.y)
                                && p.x < (b.x - a.x) * (p.y - a.y) / (b.y - a.y) + a.x
                            {
                                inside = !inside;
                            }
                        }
                        if inside {
                            out.push(self.index[s]);
                        }
                    }
                }
            }
        }
    }

    /// Every projected point (visible or hidden behind others) with its screen position.
    pub fn projected_points(&self) -> impl Iterator<Item = (u32, Vec2)> + '_ {
        (0..self.index.len()).map(|s| (self.index[s], self.xy[s]))
    }

    /// Every visible point (passes the depth test) with its screen position.
    pub fn visible_points(&self) -> impl Iterator<Item = (u32, Vec2)> + '_ {
        (0..self.index.len())
            .filter(|&s| self.front[s])
            .map(|s| (self.index[s], self.xy[s]))
    }

    /// The nearest (smallest depth) visible point within `radius` px of `at`, e.g. the seed of a
    /// region grow under the mouse.
    pub fn pick(&self, at: Vec2, radius: f32) -> Option<u32> {
        let r2 = radius * radius;
        let mut best: Option<(f32, u32)> = None;
        let lo = at - Vec2::splat(radius);
        let hi = at + Vec2::splat(radius);
        self.for_each_in_box(lo, hi, SelectMode::VisibleOnly, |s| {
            if (self.xy[s] - at).length_squared() <= r2
                && best.is_none_or(|(d, _)| self.depth[s] < d)
            {
                best = Some((self.depth[s], self.index[s]));
            }
        });
        best.map(|(_, i)| i)
    }
}

/// The points a brush stroke has covered so far, each once: one bit per cloud point.
#[derive(Debug, Clone)]
pub struct StrokeSelection {
    seen: Vec<u64>,
    indices: Vec<u32>,
    scratch: Vec<u32>,
}

impl StrokeSelection {
    /// An empty stroke over a cloud of `n` points.
    pub fn new(n: usize) -> Self {
        StrokeSelection {
            seen: vec![0; n.div_ceil(64)],
            indices: Vec::new(),
            scratch: Vec::new(),
        }
    }

    /// Add one brush dab; returns the points it added (not covered by earlier dabs).
    pub fn add_dab(
        &mut self,
        view: &ProjectedView,
        centre: Vec2,
        radius: f32,
        mode: SelectMode,
    ) -> &[u32] {
        self.scratch.clear();
        view.select_into(&Shape::Brush { centre, radius }, mode, &mut self.scratch);
        let start = self.indices.len();
        for &i in &self.scratch {
            let (word, bit) = ((i / 64) as usize, i % 64);
            if let Some(w) = self.seen.get_mut(word) {
                if *w & (1 << bit) == 0 {
                    *w |= 1 << bit;
                    self.indices.push(i);
                }
            }
        }
        &self.indices[start..]
    }

    /// Add dabs along the segment `from -> to`, spaced at half the radius, so fast mouse moves
    /// leave no gaps. Returns the points added.
    pub fn add_segment(
        &mut self,
        view: &ProjectedView,
        from: Vec2,
        to: Vec2,
        radius: f32,
        mode: SelectMode,
    ) -> &[u32] {
        let start = self.indices.len();
        let steps = ((to - from).length() / (radius * 0.5).max(0.5))
            .ceil()
            .max(1.0) as usize;
        for k in 0..=steps {
            let t = k as f32 / steps as f32;
            self.add_dab(view, from.lerp(to, t), radius, mode);
        }
        &self.indices[start..]
    }

    /// Every point of the stroke, in the order covered.
    pub fn indices(&self) -> &[u32] {
        &self.indices
    }

    pub fn clear(&mut self) {
        self.seen.iter_mut().for_each(|w| *w = 0);
        self.indices.clear();
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use glam::Vec3;

    fn view_of(points: &[[f32; 3]], options: &ProjectionOptions) -> ProjectedView {
        let view =
            glam::camera::rh::view::look_at_mat4(Vec3::new(0.0, 0.0, 5.0), Vec3::ZERO, Vec3::Y);
        let proj =
            glam::camera::rh::proj::directx::perspective(60f32.to_radians(), 1.0, 0.1, 100.0);
        ProjectedView::new(points, None, proj * view, [100, 100], options)
    }

    #[test]
    fn nearer_point_hides_the_one_behind() {
        let pts = [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]];
        let v = view_of(&pts, &ProjectionOptions::default());
        let brush = Shape::Brush {
            centre: Vec2::new(50.0, 50.0),
            radius: 3.0,
        };
        assert_eq!(v.select(&brush, SelectMode::VisibleOnly), vec![1]);
        let mut through = v.select(&brush, SelectMode::Through);
        through.sort();
        assert_eq!(through, vec![0, 1]);
        assert_eq!(v.pick(Vec2::new(50.0, 50.0), 2.0), Some(1));
    }

    #[test]
    fn points_behind_camera_or_outside_are_skipped() {
        let pts = [[0.0, 0.0, 10.0], [100.0, 0.0, 0.0], [0.0, 0.0, 0.0]];
        let v = view_of(&pts, &ProjectionOptions::default());
        assert_eq!(v.projected_count(), 1);
    }

    #[test]
    fn polygon_even_odd() {
        let square = [
            Vec2::new(0.0, 0.0),
            Vec2::new(10.0, 0.0),
            Vec2::new(10.0, 10.0),
            Vec2::new(0.0, 10.0),
        ];
        assert!(point_in_polygon(Vec2::new(5.0, 5.0), &square));
        assert!(!point_in_polygon(Vec2::new(15.0, 5.0), &square));
        // A pentagram: the centre pentagon is covered twice, so even-odd leaves it outside,
        // while a tip is inside.
        let star: Vec<Vec2> = (0..5)
            .map(|k| {
                let a = (90.0f32 + 144.0 * k as f32).to_radians();
                Vec2::new(a.cos(), a.sin()) * 10.0
            })
            .collect();
        assert!(!point_in_polygon(Vec2::ZERO, &star));
        assert!(point_in_polygon(Vec2::new(0.0, 8.0), &star));
    }

    #[test]
    fn stroke_counts_each_point_once() {
        let pts: Vec<[f32; 3]> = (0..100)
            .map(|i| {
                [
                    (i % 10) as f32 * 0.2 - 1.0,
                    (i / 10) as f32 * 0.2 - 1.0,
                    0.0,
                ]
            })
            .collect();
        let v = view_of(
            &pts,
            &ProjectionOptions {
                point_size_px: 1.0,
                ..Default::default()
            },
        );
        let mut s = StrokeSelection::new(pts.len());
        let a = s
            .add_dab(&v, Vec2::new(50.0, 50.0), 20.0, SelectMode::VisibleOnly)
            .len();
        let b = s
            .add_dab(&v, Vec2::new(50.0, 50.0), 20.0, SelectMode::VisibleOnly)
            .len();
        assert!(a > 0);
        assert_eq!(b, 0);
        let mut all = s.indices().to_vec();
        all.sort();
        all.dedup();
        assert_eq!(all.len(), s.indices().len());
    }
}
