//! `thin` against scikit-image's `morphology.thin`, which implements the same
//! Guo-Hall algorithm as MATLAB's `bwmorph(BW,'thin',n)`. The fixtures in
//! `data/thin_skimage.txt` were made by `data/gen_thin_skimage.py`
//! (scikit-image 0.26); Python is not needed to run this test.

use arcmap_core::morphology::{thin, BinaryImage};

struct Case {
    name: String,
    iterations: Option<u32>,
    input: BinaryImage,
    expected: BinaryImage,
}

fn parse_rows(rows: &[&str]) -> BinaryImage {
    BinaryImage::from_text(&rows.join("\n"))
}

fn cases() -> Vec<Case> {
    let text = include_str!("data/thin_skimage.txt");
    let mut out = Vec::new();
    let mut lines = text.lines().peekable();
    while let Some(line) = lines.next() {
        let Some(rest) = line.strip_prefix("case ") else {
            continue;
        };
        let mut parts = rest.split_whitespace();
        let name = parts.next().unwrap().to_string();
        let iterations = match parts.next().unwrap() {
            "inf" => None,
            n => Some(n.parse().unwrap()),
        };
        let mut input = Vec::new();
        for l in lines.by_ref() {
            if l == "->" {
                break;
            }
            input.push(l);
        }
        let mut expected = Vec::new();
        while let Some(l) = lines.peek() {
            if l.is_empty() {
                break;
            }
            expected.push(*l);
            lines.next();
        }
        out.push(Case {
            name,
            iterations,
            input: parse_rows(&input),
            expected: parse_rows(&expected),
        });
    }
    out
}

#[test]
fn thin_matches_scikit_image() {
    let cases = cases();
    assert!(cases.len() >= 40, "fixtures not parsed: {}", cases.len());
    for c in &cases {
        assert_eq!(c.input.width, c.expected.width, "{}", c.name);
        let got = thin(&c.input, c.iterations);
        assert_eq!(
            got,
            c.expected,
            "{} n={:?}\ngot:\n{}\nexpected:\n{}",
            c.name,
            c.iterations,
            got.to_text(),
            c.expected.to_text()
        );
    }
}

#[test]
fn filled_rectangle_thins_to_its_known_skeleton() {
    // An 8 x 12 block (rows 2..10, columns 2..14) thins to a 5-pixel
    // horizontal segment on row 6, columns 5..10 (Guo-Hall shortens the
    // medial line of a rectangle; scikit-image agrees).
    let c = cases()
        .into_iter()
        .find(|c| c.name == "filled_rectangle" && c.iterations.is_none())
        .unwrap();
    let got = thin(&c.input, None);
    assert_eq!(got, c.expected);
    let expect: Vec<(usize, usize)> = (5..10).map(|c| (6, c)).collect();
    let ones: Vec<(usize, usize)> = (0..got.height)
        .flat_map(|r| (0..got.width).map(move |c| (r, c)))
        .filter(|&(r, c)| got.get(r, c))
        .collect();
    assert_eq!(ones, expect);
}
