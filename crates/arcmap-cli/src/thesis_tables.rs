//! The thesis's result tables as data: Table 3.1 (the two chapter 3
//! examples) and Tables 4.1-4.6 (rooms 1-3 with wall following and with
//! Voronoi tracing), copied from the text of sections 3.6 and 4.3.
//!
//! Units are the thesis's: mean absolute error in pixels (1 cm cells), fill
//! ratio in percent, CPU time in seconds of MATLAB on a Pentium 4 (the
//! footnote of Table 4.3 says "P4 3.06 MHz"; GHz is meant).

/// The five methods in the order the thesis's tables list them.
pub const METHODS: [&str; 5] = ["BU", "MP", "VT", "ATM", "DM"];

/// The seven methods of the journal version (Barshan, IJRR 26(8), 2007):
/// the thesis's five in their table order, then PM and TBF, which have no
/// thesis values.
pub const ALL_METHODS: [&str; 7] = ["BU", "MP", "VT", "ATM", "DM", "PM", "TBF"];

/// The eight scenarios of `arcmap reproduce`, in the order of the tables.
pub const SCENARIOS: [&str; 8] = [
    "example1", "example2", "room1-wf", "room2-wf", "room3-wf", "room1-vd", "room2-vd", "room3-vd",
];

/// One method's figures for one scenario in the thesis.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ThesisValues {
    /// Mean absolute error, pixels (Tables 3.1, 4.1, 4.4).
    pub mae_px: f64,
    /// Fill ratio, percent (Tables 3.1, 4.2, 4.5).
    pub fill_pct: f64,
    /// CPU time, seconds (Tables 3.1, 4.3, 4.6).
    pub cpu_s: f64,
}

/// Per method (in [`METHODS`] order): the values for the columns of one
/// table.
type Columns<const N: usize> = [[f64; N]; 5];

/// Table 3.1, mean absolute error: example 1, example 2.
const T31_MAE: Columns<2> = [
    [19.7, 25.3],
    [26.4, 41.2],
    [21.4, 22.4],
    [6.9, 14.0],
    [20.7, 8.4],
];
/// Table 3.1, fill ratio.
const T31_FILL: Columns<2> = [
    [86.4, 100.0],
    [72.7, 100.0],
    [77.3, 99.8],
    [13.2, 45.3],
    [94.0, 100.0],
];
/// Table 3.1, CPU time.
const T31_CPU: Columns<2> = [
    [30.9, 32.0],
    [0.67, 1.35],
    [0.17, 0.20],
    [300.3, 320.4],
    [2.1, 7.12],
];

/// Table 4.1, mean absolute error with WF: rooms 1, 2, 3.
const T41: Columns<3> = [
    [5.2, 4.8, 5.9],
    [7.8, 9.1, 7.0],
    [6.2, 7.6, 7.1],
    [11.4, 11.4, 12.0],
    [3.2, 4.0, 3.5],
];
/// Table 4.2, fill ratio with WF.
const T42: Columns<3> = [
    [89.8, 91.8, 83.0],
    [96.7, 96.1, 90.5],
    [85.7, 88.5, 80.9],
    [63.7, 63.6, 57.2],
    [92.7, 94.4, 88.5],
];
/// Table 4.3, CPU time with WF.
const T43: Columns<3> = [
    [6.2, 9.0, 5.6],
    [2.7, 2.1, 2.4],
    [0.1, 0.1, 0.1],
    [941.2, 3850.8, 661.3],
    [1.7, 1.8, 1.9],
];
/// Table 4.4, mean absolute error with VD tracing.
const T44: Columns<3> = [
    [4.7, 4.8, 4.4],
    [6.1, 7.2, 6.8],
    [7.4, 8.4, 7.6],
    [6.4, 8.5, 7.1],
    [4.5, 4.7, 5.3],
];
/// Table 4.5, fill ratio with VD tracing.
const T45: Columns<3> = [
    [93.0, 94.6, 94.0],
    [93.2, 97.1, 95.0],
    [91.4, 90.7, 89.8],
    [74.2, 71.5, 72.7],
    [93.4, 96.7, 93.7],
];
/// Table 4.6, CPU time with VD tracing.
const T46: Columns<3> = [
    [7.9, 4.6, 5.3],
    [2.2, 2.6, 2.7],
    [0.1, 0.1, 0.1],
    [1206.7, 898.3, 597.0],
    [1.7, 1.6, 2.1],
];

/// The thesis's figures for `method` (`"BU"`, `"MP"`, `"VT"`, `"ATM"`,
/// `"DM"`, any case) in `scenario` (one of [`SCENARIOS`]), or `None` for
/// an unknown name.
pub fn thesis_values(scenario: &str, method: &str) -> Option<ThesisValues> {
    let m = METHODS
        .iter()
        .position(|n| n.eq_ignore_ascii_case(method))?;
    let pick = |mae: f64, fill: f64, cpu: f64| ThesisValues {
        mae_px: mae,
        fill_pct: fill,
        cpu_s: cpu,
    };
    match scenario {
        "example1" | "example2" => {
            let c = usize::from(scenario == "example2");
            Some(pick(T31_MAE[m][c], T31_FILL[m][c], T31_CPU[m][c]))
        }
        _ => {
            let (room, planner) = scenario.split_once('-')?;
            let c = match room {
                "room1" => 0,
                "room2" => 1,
                "room3" => 2,
                _ => return None,
            };
            match planner {
                "wf" => Some(pick(T41[m][c], T42[m][c], T43[m][c])),
                "vd" => Some(pick(T44[m][c], T45[m][c], T46[m][c])),
                _ => None,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_scenario_and_method_has_values() {
        for s in SCENARIOS {
            for m in METHODS {
                let v = thesis_values(s, m).unwrap();
                assert!(v.mae_px > 0.0 && v.fill_pct > 0.0 && v.cpu_s > 0.0);
            }
        }
        assert_eq!(thesis_values("room4-wf", "DM"), None);
        assert_eq!(thesis_values("room1-wf", "XX"), None);
    }

    #[test]
    fn spot_checks_against_the_text() {
        assert_eq!(thesis_values("example2", "DM").unwrap().cpu_s, 7.12);
        assert_eq!(thesis_values("example1", "ATM").unwrap().fill_pct, 13.2);
        assert_eq!(thesis_values("room2-wf", "ATM").unwrap().cpu_s, 3850.8);
        assert_eq!(thesis_values("room1-wf", "DM").unwrap().mae_px, 3.2);
        assert_eq!(thesis_values("room3-vd", "MP").unwrap().fill_pct, 95.0);
        assert_eq!(thesis_values("room1-vd", "bu").unwrap().cpu_s, 7.9);
    }
}
