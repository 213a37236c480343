//! Reports of evaluations as text: one evaluation (per-class table, mIoU, accuracy, coverage, the
//! IoU rules used) and the paper's Table 1 (rows = the four methods, columns = the 11 classes +
//! mIoU with background counted + mIoU by the ScanNet rule), each as Markdown, CSV and JSON.
//! Formatting only; the numbers come from `iou` and `paper`.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use super::iou::{ClassScore, IouRules, Scores};

/// The methods of the paper's Table 1, in its row order.
pub const TABLE1_METHODS: [&str; 4] = ["csail-colmap", "csail-bp", "ovseg-colmap", "ovseg-bp"];

/// Which IoU a report holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EvalMode {
    Standard,
    Paper,
}

/// One evaluation. JSON: top-level `miou` and `accuracy` (fractions 0..1 or null), `classes`
/// (name, id, iou or null, tp, fp, fn), plus mode, `rules` (standard mode: `unpainted`
/// ignore|background, `scannet`), `miou_scannet`, `warning`, coverage and the inputs' names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    pub mode: EvalMode,
    pub prediction: String,
    pub ground_truth: String,
    pub miou: Option<f64>,
    pub accuracy: Option<f64>,
    /// Share of ground-truth points that found a partner (cross-reconstruction scoring); `None`
    /// when prediction and ground truth are the same points.
    pub coverage: Option<f64>,
    pub classes: Vec<ClassScore>,
    /// Standard mode: the IoU rules of `miou` (`None`: paper mode).
    #[serde(default)]
    pub rules: Option<IouRules>,
    /// Standard mode: mIoU of the same labellings by the ScanNet rule.
    #[serde(default)]
    pub miou_scannet: Option<f64>,
    /// Ground-truth points counted as background.
    #[serde(default)]
    pub gt_background: u64,
    /// Something the reader must know about the numbers (e.g. no background in the ground truth).
    #[serde(default)]
    pub warning: Option<String>,
}

impl EvalReport {
    pub fn new(
        mode: EvalMode,
        prediction: String,
        ground_truth: String,
        scores: Scores,
        coverage: Option<f64>,
    ) -> Self {
        Self {
            mode,
            prediction,
            ground_truth,
            miou: scores.miou,
            accuracy: scores.accuracy,
            coverage,
            warning: scores.no_background_warning().map(str::to_string),
            rules: scores.rules,
            miou_scannet: scores.miou_scannet,
            gt_background: scores.gt_background,
            classes: scores.classes,
        }
    }

    /// The line naming the rules (standard) or the paper's procedure.
    pub fn rule_line(&self) -> String {
        match (self.mode, self.rules) {
            (EvalMode::Standard, Some(r)) => format!("rules: {}", r.describe()),
            _ => "rules: the paper's (unlabeled and background take part in no class)".into(),
        }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    pub fn to_markdown(&self) -> String {
        let mut s = String::new();
        let mode = match self.mode {
            EvalMode::Standard => "standard",
            EvalMode::Paper => "paper",
        };
        let _ = writeln!(
            s,
            "Prediction `{}` vs ground truth `{}` ({mode} IoU)\n",
            self.prediction, self.ground_truth
        );
        let _ = writeln!(s, "| class | id | IoU (%) | TP | FP | FN |");
        let _ = writeln!(s, "|---|---:|---:|---:|---:|---:|");
        for c in &self.classes {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} |",
                c.name,
                c.id,
                percent(c.iou),
                c.tp,
                c.fp,
                c.fn_
            );
        }
        let _ = writeln!(
            s,
            "\nmIoU: {} %  \naccuracy: {} %  ",
            percent(self.miou),
            percent(self.accuracy)
        );
        if self.rules.is_some_and(|r| !r.scannet) {
            let _ = writeln!(
                s,
                "mIoU (ScanNet rule, background ignored): {} %  ",
                percent(self.miou_scannet)
            );
        }
        if let Some(c) = self.coverage {
            let _ = writeln!(s, "coverage: {} %  ", percent(Some(c)));
        }
        let _ = writeln!(s, "{}", self.rule_line());
        if let Some(w) = &self.warning {
            let _ = writeln!(s, "\nwarning: {w}");
        }
        s
    }

    pub fn to_csv(&self) -> String {
        let mut s = String::from("class,id,iou,tp,fp,fn\n");
        for c in &self.classes {
            let _ = writeln!(
                s,
                "{},{},{},{},{},{}",
                csv_field(&c.name),
                c.id,
                fraction(c.iou),
                c.tp,
                c.fp,
                c.fn_
            );
        }
        let _ = writeln!(s, "miou,,{},,,", fraction(self.miou));
        let _ = writeln!(s, "accuracy,,{},,,", fraction(self.accuracy));
        if self.rules.is_some() {
            let _ = writeln!(s, "miou_scannet,,{},,,", fraction(self.miou_scannet));
        }
        if self.coverage.is_some() {
            let _ = writeln!(s, "coverage,,{},,,", fraction(self.coverage));
        }
        let _ = writeln!(s, "rules,,{},,,", csv_field(&self.rule_line()));
        if let Some(w) = &self.warning {
            let _ = writeln!(s, "warning,,{},,,", csv_field(w));
        }
        s
    }
}

/// IoU as a percentage with one decimal, "-" when undefined.
fn percent(v: Option<f64>) -> String {
    v.map(|v| format!("{:.1}", v * 100.0))
        .unwrap_or_else(|| "-".into())
}

/// IoU as a fraction with six decimals, empty when undefined.
fn fraction(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.6}")).unwrap_or_default()
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// One row of Table 1: a method and its report, or why there is none.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table1Row {
    pub method: String,
    pub report: Option<EvalReport>,
    /// Why `report` is missing (e.g. the method's result file does not exist).
    pub missing: Option<String>,
    /// How it was scored when that needs saying (e.g. the alignment of its own reconstruction).
    #[serde(default)]
    pub note: Option<String>,
}

/// The paper's Table 1: per-class IoU and mIoU of each method.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table1 {
    /// Class names in column order (label ids 1..).
    pub classes: Vec<String>,
    pub rows: Vec<Table1Row>,
}

impl Table1 {
    /// A table whose class columns are those of the first report (all reports share the table).
    pub fn new(rows: Vec<Table1Row>) -> Self {
        let classes = rows
            .iter()
            .find_map(|r| r.report.as_ref())
            .map(|r| r.classes.iter().map(|c| c.name.clone()).collect())
            .unwrap_or_default();
        Self { classes, rows }
    }

    /// Whether the rows are standard IoU (then a ScanNet-rule mIoU column is shown).
    fn standard(&self) -> bool {
        self.rows
            .iter()
            .filter_map(|r| r.report.as_ref())
            .any(|r| r.rules.is_some())
    }

    fn cell(row: &Table1Row, class: &str) -> Option<f64> {
        row.report
            .as_ref()?
            .classes
            .iter()
            .find(|c| c.name == class)?
            .iou
    }

    pub fn to_markdown(&self) -> String {
        let standard = self.standard();
        let extra = usize::from(standard);
        let mut s = String::from("| method |");
        for c in &self.classes {
            let _ = write!(s, " {c} |");
        }
        s.push_str(" mIoU |");
        if standard {
            s.push_str(" mIoU ScanNet rule |");
        }
        s.push_str("\n|---|");
        for _ in 0..=self.classes.len() + extra {
            s.push_str("---:|");
        }
        s.push('\n');
        for row in &self.rows {
            let _ = write!(s, "| {} |", row.method);
            match &row.report {
                Some(r) => {
                    for c in &self.classes {
                        let _ = write!(s, " {} |", percent(Self::cell(row, c)));
                    }
                    let _ = write!(s, " {} |", percent(r.miou));
                    if standard {
                        let _ = write!(s, " {} |", percent(r.miou_scannet));
                    }
                }
                None => {
                    for _ in 0..=self.classes.len() + extra {
                        s.push_str(" n/a |");
                    }
                }
            }
            s.push('\n');
        }
        s.push_str(
            "\nIoU in %; \"-\" = class in neither ground truth nor prediction; n/a = no result.\n",
        );
        let first = self.rows.iter().find_map(|r| r.report.as_ref());
        if let Some(r) = first {
            let _ = writeln!(s, "{}", r.rule_line());
            if standard {
                s.push_str(
                    "mIoU ScanNet rule: the same labellings with background ground truth ignored \
                     like unlabeled (comparable with ScanNet's script).\n",
                );
            }
            if let Some(w) = &r.warning {
                let _ = writeln!(s, "warning: {w}");
            }
        }
        for row in &self.rows {
            if let Some(why) = &row.missing {
                let _ = writeln!(s, "- {}: {why}", row.method);
            }
            if let Some(note) = &row.note {
                let _ = writeln!(s, "- {}: {note}", row.method);
            }
            if let Some(c) = row.report.as_ref().and_then(|r| r.coverage) {
                let _ = writeln!(
                    s,
                    "- {}: coverage {} % (ground-truth points with a partner)",
                    row.method,
                    percent(Some(c))
                );
            }
        }
        s
    }

    pub fn to_csv(&self) -> String {
        let mut s = String::from("method");
        for c in &self.classes {
            let _ = write!(s, ",{}", csv_field(c));
        }
        s.push_str(",miou,miou_scannet,accuracy,coverage,rules\n");
        for row in &self.rows {
            s.push_str(&csv_field(&row.method));
            for c in &self.classes {
                let _ = write!(s, ",{}", fraction(Self::cell(row, c)));
            }
            let r = row.report.as_ref();
            let _ = writeln!(
                s,
                ",{},{},{},{},{}",
                fraction(r.and_then(|r| r.miou)),
                fraction(r.and_then(|r| r.miou_scannet)),
                fraction(r.and_then(|r| r.accuracy)),
                fraction(r.and_then(|r| r.coverage)),
                r.map(|r| csv_field(&r.rule_line())).unwrap_or_default()
            );
        }
        s
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::eval::standard_iou;
    use crate::labels::LabelTable;

    #[test]
    fn formats_carry_the_numbers() {
        let t = LabelTable::builtin();
        let scores = standard_iou(&[1, 1, 2, 0], &[1, 2, 2, 5], &t).unwrap();
        let r = EvalReport::new(
            EvalMode::Standard,
            "p.ply".into(),
            "g.ply".into(),
            scores,
            None,
        );
        let json: serde_json::Value = serde_json::from_str(&r.to_json()).unwrap();
        assert_eq!(json["miou"].as_f64(), Some(0.5));
        assert_eq!(json["accuracy"].as_f64(), Some(2.0 / 3.0));
        assert_eq!(json["classes"][0]["name"], "bed");
        assert_eq!(json["classes"][0]["fn"], 1);
        assert!(json["classes"][4]["iou"].is_null());
        assert!(
            r.to_markdown().contains("| bed | 1 | 50.0 | 1 | 0 | 1 |"),
            "{}",
            r.to_markdown()
        );
        assert_eq!(json["rules"]["unpainted"], "ignore");
        assert_eq!(json["rules"]["scannet"], false);
        assert_eq!(json["miou_scannet"].as_f64(), Some(0.5));
        assert!(json["warning"]
            .as_str()
            .unwrap()
            .contains("use --unpainted background"));
        let md = r.to_markdown();
        assert!(
            md.contains("mIoU (ScanNet rule, background ignored): 50.0 %"),
            "{md}"
        );
        assert!(md.contains("rules: background counted"), "{md}");
        assert!(md.contains("warning: ground truth has no background points: false positives on unpainted points are not counted; use --unpainted background"), "{md}");
        // With a background point the warning goes; the bed on it is a false positive of bed,
        // which the ScanNet-rule mIoU does not see.
        let with_bg = standard_iou(&[1, 1, 2, 12], &[1, 2, 2, 1], &t).unwrap();
        let r2 = EvalReport::new(EvalMode::Standard, "p".into(), "g".into(), with_bg, None);
        assert_eq!(r2.warning, None);
        assert_eq!(r2.gt_background, 1);
        assert_eq!(r2.miou, Some((1.0 / 3.0 + 0.5) / 2.0));
        assert_eq!(r2.miou_scannet, Some(0.5));
        assert!(
            r2.to_csv().contains("miou_scannet,,0.500000,,,\n"),
            "{}",
            r2.to_csv()
        );
        assert!(
            r.to_csv().contains("shelf,2,0.500000,1,1,0\n"),
            "{}",
            r.to_csv()
        );
        let table = Table1::new(vec![
            Table1Row {
                method: "csail-bp".into(),
                report: Some(r),
                missing: None,
                note: None,
            },
            Table1Row {
                method: "ovseg-bp".into(),
                report: None,
                missing: Some("no result file".into()),
                note: None,
            },
        ]);
        let md = table.to_markdown();
        assert!(md.starts_with("| method | bed | shelf | table |"), "{md}");
        assert!(md.contains("| csail-bp | 50.0 | 50.0 | - |"), "{md}");
        assert!(md.contains("- ovseg-bp: no result file"), "{md}");
        // the rules, the ScanNet-rule column and the missing-background warning are said
        assert!(md.contains(" mIoU | mIoU ScanNet rule |"), "{md}");
        assert!(md.contains("rules: background counted"), "{md}");
        assert!(
            md.contains("warning: ground truth has no background points"),
            "{md}"
        );
        let csv = table.to_csv();
        assert!(
            csv.lines()
                .nth(1)
                .unwrap()
                .starts_with("csail-bp,0.500000,0.500000,,"),
            "{csv}"
        );
        let json: serde_json::Value = serde_json::from_str(&table.to_json()).unwrap();
        assert_eq!(json["rows"][0]["report"]["miou"].as_f64(), Some(0.5));
    }
}
