//! SRT and WebVTT parsing on real-world quirks (BOM, CRLF, tags, overlaps, bad numbering,
//! sloppy timestamps), errors with line numbers, the frame <-> cue map, and a property test that
//! no input makes the parsers panic.

#![allow(clippy::unwrap_used)]

use std::path::Path;

use proptest::prelude::*;
use tourlabel::subtitles::{
    cues_at, frame_cue_map, parse_srt, parse_vtt, read_subtitles, to_srt, Cue, SubtitleError,
};

fn srt(text: &str) -> Vec<Cue> {
    parse_srt(text, Path::new("t.srt")).unwrap()
}

fn vtt(text: &str) -> Vec<Cue> {
    parse_vtt(text, Path::new("t.vtt")).unwrap()
}

fn error_line(r: Result<Vec<Cue>, SubtitleError>) -> (usize, String) {
    match r {
        Err(e @ SubtitleError::Parse { line, .. }) => (line, e.to_string()),
        other => panic!("expected a parse error, got {other:?}"),
    }
}

#[test]
fn plain_srt() {
    let c = srt("1\n00:00:01,000 --> 00:00:02,500\nHello there\n\n2\n00:00:03,000 --> 00:00:04,000\nA lamp\nand a bed\n\n");
    assert_eq!(c.len(), 2);
    assert_eq!(
        (c[0].index, c[0].start, c[0].end, c[0].text.as_str()),
        (1, 1.0, 2.5, "Hello there")
    );
    assert_eq!(c[1].text, "A lamp\nand a bed");
}

#[test]
fn bom_crlf_and_missing_final_blank_line() {
    let c = srt("\u{FEFF}1\r\n00:00:01,000 --> 00:00:02,000\r\nFirst\r\n\r\n2\r\n00:00:02,000 --> 00:00:03,000\r\nLast line");
    assert_eq!(c.len(), 2);
    assert_eq!(c[0].index, 1);
    assert_eq!(c[1].text, "Last line");
    // Old Mac line ends are not supported as line breaks by SRT players either, but BOM on
    // VTT is.
    let v = vtt("\u{FEFF}WEBVTT\r\n\r\n00:01.000 --> 00:02.000\r\nHi");
    assert_eq!(v[0].text, "Hi");
}

#[test]
fn html_and_ass_tags_are_stripped() {
    let c = srt("1\n00:00:01,000 --> 00:00:02,000\n<i>the</i> <b>queen</b> <font color=\"#ffff00\">bed</font>\n{\\an8}<u>top</u> &amp; more\n");
    assert_eq!(c[0].text, "the queen bed\ntop & more");
}

#[test]
fn overlapping_and_out_of_order_cues_are_kept_and_sorted() {
    let c = srt("5\n00:00:05,000 --> 00:00:08,000\nlate\n\n2\n00:00:01,000 --> 00:00:06,000\nearly, overlaps\n\n2\n00:00:03,000 --> 00:00:04,000\nsame index\n");
    let starts: Vec<f64> = c.iter().map(|c| c.start).collect();
    assert_eq!(starts, [1.0, 3.0, 5.0]);
    let idx: Vec<u32> = c.iter().map(|c| c.index).collect();
    assert_eq!(idx, [2, 2, 5]);
    assert_eq!(cues_at(&c, 5.5, 0.0), [0, 2]);
}

#[test]
fn missing_indices_and_missing_blank_lines() {
    // No numbers at all, and a cue that follows the previous text without a blank line.
    let c = srt("00:00:01,000 --> 00:00:02,000\nfirst\n00:00:02,000 --> 00:00:03,000\nsecond\n3\n00:00:04,000 --> 00:00:05,000\nthird\n");
    let t: Vec<(u32, &str)> = c.iter().map(|c| (c.index, c.text.as_str())).collect();
    assert_eq!(t, [(1, "first"), (2, "second"), (3, "third")]);
}

#[test]
fn sloppy_timestamps_a_human_would_accept() {
    let c = srt("1\n00:00:01.000 --> 00:00:02.5\na\n\n2\n1:02.5 --> 1:04,25\nb\n\n3\n01:00:00 --> 01:00:01,000 X1:10 X2:100 Y1:10 Y2:50\nc\n\n4\n 00:00:07,000  -->  00:00:08,000 \nd\n");
    let t: Vec<(f64, f64)> = c.iter().map(|c| (c.start, c.end)).collect();
    assert_eq!(t, [(1.0, 2.5), (7.0, 8.0), (62.5, 64.25), (3600.0, 3601.0)]);
}

#[test]
fn bad_timestamps_name_the_line() {
    let (line, msg) = error_line(parse_srt(
        "1\n00:00:01,000 --> 00:00:02,000\nok\n\n2\n00:00:0x,000 --> 00:00:03,000\nbad\n",
        Path::new("tour.srt"),
    ));
    assert_eq!(line, 6);
    assert!(
        msg.contains("tour.srt") && msg.contains("line 6") && msg.contains("start time"),
        "{msg}"
    );
    let (line, msg) = error_line(parse_srt(
        "1\n00:00:05,000 --> 00:00:02,000\nbackwards\n",
        Path::new("t.srt"),
    ));
    assert_eq!(line, 2);
    assert!(msg.contains("before it starts"), "{msg}");
    let (line, _) = error_line(parse_srt(
        "\n\n1\n00:00:01,000 --> 00:01:75,000\nx\n",
        Path::new("t.srt"),
    ));
    assert_eq!(line, 4);
    let (line, msg) = error_line(parse_srt("1\nhello\n", Path::new("t.srt")));
    assert_eq!(line, 2);
    assert!(msg.contains("timing line"), "{msg}");
    let (line, msg) = error_line(parse_srt("just some prose\n", Path::new("t.srt")));
    assert_eq!(line, 1);
    assert!(msg.contains("cue number or a timing line"), "{msg}");
    let (line, _) = error_line(parse_srt(
        "1\n00:00:01,000 --> 00:00:02,000 junk\nx\n",
        Path::new("t.srt"),
    ));
    assert_eq!(line, 2);
}

#[test]
fn vtt_settings_notes_styles_and_voice_tags() {
    let text = "WEBVTT - house tour\nKind: captions\n\nNOTE this is a comment\nthat spans lines\n\nSTYLE\n::cue { color: yellow }\n\nREGION\nid:left\n\nintro\n00:00:01.000 --> 00:00:03.000 align:start position:10% line:0\n<v Anna>Welcome to the <c.loud>living room</c></v>\n\n7\n00:04.500 --> 00:06.000\nThe <00:00:05.000>sofa is <i>new</i>\n\n00:07.000 --> 00:08.000\nlast";
    let c = vtt(text);
    let t: Vec<(u32, f64, f64, &str)> = c
        .iter()
        .map(|c| (c.index, c.start, c.end, c.text.as_str()))
        .collect();
    assert_eq!(
        t,
        [
            (1, 1.0, 3.0, "Welcome to the living room"),
            (7, 4.5, 6.0, "The sofa is new"),
            (3, 7.0, 8.0, "last")
        ]
    );
}

#[test]
fn vtt_errors_name_the_line() {
    let (line, msg) = error_line(parse_vtt(
        "1\n00:00:01.000 --> 00:00:02.000\nx\n",
        Path::new("a.vtt"),
    ));
    assert_eq!(line, 1);
    assert!(msg.contains("WEBVTT"), "{msg}");
    let (line, _) = error_line(parse_vtt(
        "WEBVTT\n\n00:01.000 --> 00:0z.000\nx\n",
        Path::new("a.vtt"),
    ));
    assert_eq!(line, 3);
    let (line, msg) = error_line(parse_vtt(
        "WEBVTT\n\nident\nno timing\n",
        Path::new("a.vtt"),
    ));
    assert_eq!(line, 4);
    assert!(msg.contains("no timing line"), "{msg}");
}

#[test]
fn files_by_content_and_extension() {
    let dir = tempfile::tempdir().unwrap();
    let v = dir.path().join("subs.txt");
    std::fs::write(&v, "WEBVTT\n\n00:01.000 --> 00:02.000\nhi\n").unwrap();
    assert_eq!(read_subtitles(&v).unwrap()[0].text, "hi");
    let s = dir.path().join("subs.srt");
    // UTF-16 LE with BOM, as some Windows tools write.
    let mut bytes = vec![0xFF, 0xFE];
    for u in "1\r\n00:00:01,000 --> 00:00:02,000\r\nlamp\r\n".encode_utf16() {
        bytes.extend(u.to_le_bytes());
    }
    std::fs::write(&s, bytes).unwrap();
    assert_eq!(read_subtitles(&s).unwrap()[0].text, "lamp");
    let bin = dir.path().join("x.bin");
    std::fs::write(&bin, [0u8, 1, 2, 0xFF]).unwrap();
    assert!(read_subtitles(&bin).is_err());
    let missing = read_subtitles(&dir.path().join("nope.srt"))
        .unwrap_err()
        .to_string();
    assert!(missing.contains("nope.srt"), "{missing}");
}

#[test]
fn srt_round_trip() {
    let c = srt(
        "3\n00:00:01,250 --> 00:00:02,000\na <i>b</i>\nc\n\n1\n01:02:03,004 --> 01:02:04,000\nd\n",
    );
    let again = srt(&to_srt(&c));
    let strip = |v: &[Cue]| {
        v.iter()
            .map(|c| (c.start, c.end, c.text.clone()))
            .collect::<Vec<_>>()
    };
    assert_eq!(strip(&again), strip(&c));
}

#[test]
fn text_that_looks_like_markup_survives_writing() {
    // Found by the fuzz target: cue text that reads as a timing line once its tag is stripped.
    let c = srt("1\n00:00:01,000 --> 00:00:02,000\n0:00:01,000 --> 00:00:02</pi>\n\n");
    assert_eq!(c.len(), 1);
    assert_eq!(c[0].text, "0:00:01,000 --> 00:00:02");
    let text =
        "1\n00:00:01,000 --> 00:00:02,000\n&lt;i&gt; is a tag, {\\an8} too, &amp;lt; an entity\n";
    let c = srt(text);
    assert_eq!(c[0].text, "<i> is a tag, too, &lt; an entity");
    for cues in [
        c,
        srt("1\n00:00:01,000 --> 00:00:02,000\n0:00:01,000 --> 00:00:02</pi>\n"),
    ] {
        let again = srt(&to_srt(&cues));
        assert_eq!(
            again,
            cues.iter()
                .map(|c| Cue {
                    index: 1,
                    ..c.clone()
                })
                .collect::<Vec<_>>()
        );
    }
}

#[test]
fn frame_cue_map_uses_the_window() {
    let c =
        srt("1\n00:00:10,000 --> 00:00:12,000\nbed\n\n2\n00:00:20,000 --> 00:00:21,000\nlamp\n");
    let times = [7.9, 8.0, 11.0, 14.0, 14.1, 17.0, 23.0, 30.0];
    let map = frame_cue_map(&c, &times, 2.0);
    assert_eq!(
        map,
        vec![
            vec![],
            vec![0],
            vec![0],
            vec![0],
            vec![],
            vec![],
            vec![1],
            vec![]
        ]
    );
    let narrow = frame_cue_map(&c, &times, 0.0);
    assert_eq!(narrow[1], Vec::<usize>::new());
    assert_eq!(narrow[2], vec![0]);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn parsers_never_panic_on_arbitrary_text(s in "\\PC{0,300}") {
        let _ = parse_srt(&s, Path::new("p.srt"));
        let _ = parse_vtt(&s, Path::new("p.vtt"));
    }

    #[test]
    fn parsers_never_panic_on_subtitle_like_text(
        lines in proptest::collection::vec(
            prop_oneof![
                Just(String::new()),
                Just("WEBVTT".to_string()),
                Just("NOTE x".to_string()),
                "[0-9]{1,3}",
                "[0-9:.,]{0,14} ?--> ?[0-9:.,]{0,14}( [a-z:%0-9]{0,10})?",
                "[<>{}\\\\a-z &;/]{0,20}",
                "[0-9:.,]{0,14} ?--> ?[0-9:.,]{0,14}<[/a-z]{0,4}>",
            ],
            0..30,
        )
    ) {
        let text = lines.join("\n");
        let a = parse_srt(&text, Path::new("p.srt"));
        let _ = parse_vtt(&text, Path::new("p.vtt"));
        if let Ok(cues) = a {
            for c in &cues {
                prop_assert!(c.start <= c.end);
            }
            // What parses re-parses to the same cues.
            let again = parse_srt(&to_srt(&cues), Path::new("p.srt"));
            prop_assert!(again.is_ok());
            let again = again.unwrap();
            prop_assert_eq!(again.len(), cues.len());
            for (a, b) in again.iter().zip(&cues) {
                prop_assert_eq!((a.start, a.end, &a.text), (b.start, b.end, &b.text));
            }
        }
    }
}
