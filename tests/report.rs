//! The reports of `crossdem verify` (issue 5): junit.xml follows the JUnit layout CI systems
//! read, summary.json round-trips through its documented schema, report.html is self-contained
//! and report.md carries the tables.
//!
//! Most tests use a small report built by hand (two cases, a failing check, an engine error,
//! markup and control characters in the texts). Set `CROSSDEM_REPORT_TEST_OUT=DIR` to keep the
//! synthetic report's files in DIR for a look.

use crossdem::adapters::AdapterOptions;
use crossdem::compare::Bound;
use crossdem::engine::{EngineId, External};
use crossdem::reference::Source;
use crossdem::report::{self, VerifySummary};
use crossdem::run::RunOptions;
use crossdem::scene::{Criterion, Subject, Tolerance};
use crossdem::summary::{RunInfo, Summary};
use crossdem::trace::Trace;
use crossdem::verify::{self, CaseResult, Check, CheckSource, Obtained, VerifyReport};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

const TRICKY: &str = "bound <b>&amp; \"quoted\" it's > 0";

fn trace(n: usize, dt: f64, z_shift: f64) -> Trace {
    let cols: Vec<(String, String)> = [
        ("t", "s"),
        ("ball.z", "m"),
        ("floor.fn", "N"),
        ("e_kin_trans", "J"),
        ("e_total", "J"),
    ]
    .iter()
    .map(|(a, b)| (a.to_string(), b.to_string()))
    .collect();
    let mut t = Trace::new(&cols);
    for i in 0..n {
        let ti = i as f64 * dt;
        // The ball comes to rest on the floor, so max|z| is the drop height.
        let z = (0.75 - 0.5 * 9.81 * ti * ti).max(0.0) + z_shift * ti;
        let f = if (0.4..0.45).contains(&ti) { 1e5 } else { 0.0 };
        t.push_row(&[ti, z, f, 0.5 * ti * ti, 100.0 + 1e-9 * (i % 7) as f64]);
    }
    t
}

fn engine(id: EngineId, source: Source, trace: Trace, wall: f64) -> Obtained {
    let name = id.to_string();
    Obtained {
        engine: id,
        source,
        version: format!("{name}-1.0"),
        summary: Summary {
            schema: "crossdem.summary/1".into(),
            run: RunInfo {
                engine: name,
                case: "x".into(),
                dt: 1e-3,
                dt_over_critical: 0.05,
                dt_over_contact_duration: 0.02,
                stable_step: Some(0.02),
                stable_step_mode: Some("normal".into()),
                dt_over_stable: Some(0.05),
                steps: trace.len() as u64,
                particles: 1,
                threads: 1,
                wall_time_s: wall,
                particle_steps_per_s: trace.len() as f64 / wall,
                stages: Vec::new(),
                guards: None,
            },
            metrics: BTreeMap::from([("apex_1".to_string(), Some(0.7))]),
            exact: BTreeMap::new(),
        },
        trace,
    }
}

/// A resolved tolerance, as validation makes it from a scene's `[[tolerances]]` entry.
fn tolerance(
    subject: Subject,
    criterion: Criterion,
    against: Option<EngineId>,
    reason: &str,
) -> Tolerance {
    Tolerance {
        subject,
        criterion,
        of: EngineId::Crossdem,
        against,
        expected_disagreement: false,
        reason: reason.into(),
    }
}

fn column(name: &str, window: Option<(f64, f64)>) -> Subject {
    Subject::Column {
        name: name.into(),
        window,
    }
}

fn abs(a: f64) -> Criterion {
    Criterion::Within(Bound {
        abs: Some(a),
        rel: None,
        decade_s: None,
    })
}

/// The check `verify` makes, named for `case`.
fn checked(case: &str, t: &Tolerance, of: &Obtained, against: &Obtained) -> Check {
    Check {
        case: case.into(),
        ..verify::check(t, of, against)
    }
}

const YADE: EngineId = EngineId::External(External::Yade);
const LIGGGHTS: EngineId = EngineId::External(External::Liggghts);
const STORED_WHY: &str = "yade not found: no python3 with yade";
const STORED: &str = "stored (yade not found: no python3 with yade)";
const ENGINE_ERROR: &str =
    "liggghts run of `beta` failed: exit status 1\n--- stderr (last lines) ---\n\u{1b}[31mERROR: Lost atoms <3> & more\u{1b}[0m";

fn stored() -> Source {
    Source::Stored {
        reason: STORED_WHY.into(),
    }
}

/// Every 5th row, as a stored reference keeps it.
fn decimated(mut t: Trace) -> Trace {
    for s in &mut t.series {
        s.values = s.values.iter().step_by(5).copied().collect();
    }
    t
}

/// Two cases, two engines each; `alpha` has a check out of tolerance, `beta` an engine error.
/// The checks are made by `verify::check` from resolved tolerances, as `verify` makes them.
fn synthetic() -> VerifyReport {
    let core = engine(
        EngineId::Crossdem,
        Source::Live,
        trace(3000, 1e-3, 0.0),
        0.01,
    );
    // The stored trace is decimated; z drifts by 2.002e-9 m/s from the core's.
    let yade = engine(YADE, stored(), decimated(trace(3000, 1e-3, 2.002e-9)), 2.5);
    let mut near = core.clone();
    near.summary
        .metrics
        .insert("apex_1".into(), Some(0.7499988));
    let mut exact = engine(EngineId::Analytic, Source::Live, trace(0, 1e-3, 0.0), 0.0);
    exact.summary.exact.insert("apex_1".into(), 0.75);
    let alpha = CaseResult {
        case: "alpha".into(),
        description: "Ball & plane, <synthetic>".into(),
        checks: vec![
            checked(
                "alpha",
                &tolerance(
                    Subject::Metric("apex_1".into()),
                    abs(1e-5),
                    Some(EngineId::Analytic),
                    "O(dt²) energy error",
                ),
                &near,
                &exact,
            ),
            checked(
                "alpha",
                &tolerance(column("ball.z", None), abs(1e-9), Some(YADE), TRICKY),
                &core,
                &yade,
            ),
            checked(
                "alpha",
                &tolerance(
                    column("e_total", Some((0.0, 1.5))),
                    Criterion::Within(Bound {
                        abs: None,
                        rel: Some(1e-9),
                        decade_s: None,
                    }),
                    Some(YADE),
                    "energy from the same state",
                ),
                &core,
                &yade,
            ),
        ],
        engines: vec![core, yade],
        skipped: vec![],
        errors: vec![],
    };
    let mut core = engine(
        EngineId::Crossdem,
        Source::Live,
        trace(500, 1e-3, 0.0),
        0.003,
    );
    core.summary
        .metrics
        .insert("energy_max_rel_dev".into(), Some(1e-6));
    let bound = tolerance(
        Subject::Metric("energy_max_rel_dev".into()),
        Criterion::Max(3e-5),
        None,
        "Verlet",
    );
    let lost = tolerance(
        column("ball.z", None),
        abs(1e-9),
        Some(LIGGGHTS),
        "same law",
    );
    let beta = CaseResult {
        case: "beta".into(),
        description: "Second case".into(),
        checks: vec![
            checked("beta", &bound, &core, &core),
            Check::unevaluated("beta", &lost, CheckSource::Error(ENGINE_ERROR.into())),
        ],
        engines: vec![
            core,
            engine(
                EngineId::Analytic,
                Source::Live,
                trace(500, 1e-3, 0.0),
                0.001,
            ),
        ],
        skipped: vec![],
        errors: vec![(LIGGGHTS, ENGINE_ERROR.into())],
    };
    VerifyReport {
        crossdem_version: "0.1.0".into(),
        cases: vec![alpha, beta],
    }
}

struct Out {
    _tmp: Option<tempfile::TempDir>,
    dir: PathBuf,
}

fn written(report: &VerifyReport) -> Out {
    let out = match std::env::var_os("CROSSDEM_REPORT_TEST_OUT") {
        Some(d) => Out {
            _tmp: None,
            dir: PathBuf::from(d),
        },
        None => {
            let tmp = tempfile::tempdir().unwrap();
            Out {
                dir: tmp.path().to_path_buf(),
                _tmp: Some(tmp),
            }
        }
    };
    report::write_all(&out.dir, report).unwrap();
    out
}

fn read(dir: &Path, name: &str) -> String {
    std::fs::read_to_string(dir.join(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// Checks junit.xml against the rules of the JUnit schema GitLab and Jenkins read
/// (testsuites > testsuite > [properties] testcase* [system-out] [system-err];
/// testcase > at most one of failure | error | skipped; counts that add up) and returns
/// (tests, failures, errors) and the document text.
fn check_junit(xml: &str) -> (usize, usize, usize) {
    let doc = roxmltree::Document::parse(xml).expect("junit.xml is well-formed XML");
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "testsuites");
    let count = |n: roxmltree::Node, a: &str| -> usize {
        n.attribute(a)
            .unwrap_or_else(|| panic!("<{}> lacks `{a}`", n.tag_name().name()))
            .parse()
            .unwrap_or_else(|_| panic!("`{a}` is not a count"))
    };
    let time = |n: roxmltree::Node| {
        let t: f64 = n
            .attribute("time")
            .expect("time")
            .parse()
            .expect("time is a number");
        assert!(t >= 0.0 && t.is_finite());
    };
    time(root);
    fn elements<'a, 'i>(n: roxmltree::Node<'a, 'i>) -> Vec<roxmltree::Node<'a, 'i>> {
        n.children()
            .filter(|c| {
                assert!(
                    c.is_element() || (c.is_text() && c.text().unwrap().trim().is_empty()),
                    "unexpected text in <{}>",
                    n.tag_name().name()
                );
                c.is_element()
            })
            .collect()
    }
    let (mut tests, mut failures, mut errors) = (0, 0, 0);
    for suite in elements(root) {
        assert_eq!(suite.tag_name().name(), "testsuite");
        let name = suite.attribute("name").expect("testsuite name");
        time(suite);
        let kids = elements(suite);
        let order = |tag: &str| match tag {
            "properties" => 0,
            "testcase" => 1,
            "system-out" => 2,
            "system-err" => 3,
            other => panic!("<{other}> is not allowed in <testsuite>"),
        };
        let ranks: Vec<u8> = kids.iter().map(|k| order(k.tag_name().name())).collect();
        assert!(
            ranks.windows(2).all(|w| w[0] <= w[1]),
            "{name}: element order"
        );
        assert!(ranks.iter().filter(|r| **r == 0).count() <= 1);
        let (mut t, mut f, mut e) = (0, 0, 0);
        for k in kids.iter().filter(|k| k.has_tag_name("properties")) {
            for p in elements(*k) {
                assert_eq!(p.tag_name().name(), "property");
                assert!(p.attribute("name").is_some() && p.attribute("value").is_some());
            }
        }
        for case in kids.iter().filter(|k| k.has_tag_name("testcase")) {
            t += 1;
            let cname = case.attribute("name").expect("testcase name");
            assert!(cname.starts_with(&format!("{name} :: ")), "{cname}");
            assert_eq!(cname.split(" :: ").count(), 3, "{cname}");
            assert_eq!(
                case.attribute("classname"),
                Some(format!("crossdem.{name}").as_str())
            );
            time(*case);
            let outcome: Vec<_> = elements(*case)
                .into_iter()
                .filter(|c| !c.has_tag_name("system-out") && !c.has_tag_name("system-err"))
                .collect();
            assert!(outcome.len() <= 1, "{cname}: more than one outcome");
            if let Some(o) = outcome.first() {
                match o.tag_name().name() {
                    "failure" => f += 1,
                    "error" => e += 1,
                    "skipped" => {}
                    other => panic!("<{other}> is not allowed in <testcase>"),
                }
                assert!(o.attribute("message").is_some() && o.attribute("type").is_some());
            }
        }
        assert_eq!(count(suite, "tests"), t, "{name}: tests");
        assert_eq!(count(suite, "failures"), f, "{name}: failures");
        assert_eq!(count(suite, "errors"), e, "{name}: errors");
        tests += t;
        failures += f;
        errors += e;
    }
    assert_eq!(count(root, "tests"), tests);
    assert_eq!(count(root, "failures"), failures);
    assert_eq!(count(root, "errors"), errors);
    (tests, failures, errors)
}

#[test]
fn junit_follows_the_schema_and_escapes_everything() {
    let report = synthetic();
    let out = written(&report);
    let xml = read(&out.dir, "junit.xml");
    // 5 checks and one more test case for the engine error; one check out of tolerance; the
    // check against the engine that failed and the engine itself are errors.
    assert_eq!(check_junit(&xml), (6, 1, 2));
    let doc = roxmltree::Document::parse(&xml).unwrap();
    let failure = doc
        .descendants()
        .find(|n| n.has_tag_name("failure"))
        .unwrap();
    let case = failure.parent_element().unwrap();
    assert_eq!(
        case.attribute("name"),
        Some("alpha :: crossdem vs yade :: ball.z")
    );
    assert_eq!(failure.attribute("type"), Some("tolerance"));
    let message = failure.attribute("message").unwrap();
    for part in ["5.996e-9", "7.500000e-1", "|Δ| ≤ 1e-9", TRICKY] {
        assert!(message.contains(part), "{part} missing from {message}");
    }
    // The engine error: its own test case, the full text (line breaks kept, the terminal
    // escape code, which XML 1.0 forbids, replaced).
    let run = doc
        .descendants()
        .find(|n| n.attribute("name") == Some("beta :: liggghts :: run"))
        .expect("a test case for the engine error");
    let error = run.first_element_child().unwrap();
    assert_eq!(error.tag_name().name(), "error");
    let text = error.text().unwrap();
    assert!(text.contains("Lost atoms <3> & more") && text.contains('\n'));
    assert!(!xml.contains('\u{1b}'));
    assert!(text.contains('\u{FFFD}'));
}

/// A minimal JSON Schema (draft 2020-12) validator for the keywords the documented schema
/// uses: $ref to #/$defs, type, const, enum, properties, required, additionalProperties,
/// items.
fn validate(schema: &Value, root: &Value, v: &Value, at: &str) {
    if let Some(r) = schema.get("$ref").and_then(Value::as_str) {
        let name = r.strip_prefix("#/$defs/").expect("local $ref");
        return validate(&root["$defs"][name], root, v, at);
    }
    if let Some(t) = schema.get("type") {
        let types: Vec<&str> = match t {
            Value::String(s) => vec![s.as_str()],
            Value::Array(a) => a.iter().map(|x| x.as_str().unwrap()).collect(),
            _ => panic!("bad type keyword"),
        };
        let ok = types.iter().any(|t| match *t {
            "object" => v.is_object(),
            "array" => v.is_array(),
            "string" => v.is_string(),
            "number" => v.is_number(),
            "integer" => v.is_i64() || v.is_u64(),
            "null" => v.is_null(),
            "boolean" => v.is_boolean(),
            _ => panic!("unknown type {t}"),
        });
        assert!(ok, "{at}: {v} is not {types:?}");
    }
    if let Some(c) = schema.get("const") {
        assert_eq!(v, c, "{at}");
    }
    if let Some(e) = schema.get("enum").and_then(Value::as_array) {
        assert!(e.contains(v), "{at}: {v} not in {e:?}");
    }
    if let Some(req) = schema.get("required").and_then(Value::as_array) {
        for r in req {
            assert!(v.get(r.as_str().unwrap()).is_some(), "{at}: missing {r}");
        }
    }
    if let (Some(props), Some(obj)) = (
        schema.get("properties").and_then(Value::as_object),
        v.as_object(),
    ) {
        for (k, x) in obj {
            match props.get(k) {
                Some(s) => validate(s, root, x, &format!("{at}.{k}")),
                None => assert!(
                    schema.get("additionalProperties") != Some(&Value::Bool(false)),
                    "{at}: `{k}` is not in the schema"
                ),
            }
        }
    }
    if let (Some(items), Some(arr)) = (schema.get("items"), v.as_array()) {
        for (i, x) in arr.iter().enumerate() {
            validate(items, root, x, &format!("{at}[{i}]"));
        }
    }
}

fn documented_schema() -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/verify-summary.schema.json");
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

#[test]
fn summary_json_round_trips_through_its_documented_schema() {
    let report = synthetic();
    let out = written(&report);
    let text = read(&out.dir, "summary.json");
    let json: Value = serde_json::from_str(&text).unwrap();
    let schema = documented_schema();
    assert_eq!(
        schema["$schema"],
        "https://json-schema.org/draft/2020-12/schema"
    );
    validate(&schema, &schema, &json, "$");
    // Every property the schema names is described.
    fn described(s: &Value) {
        if let Some(p) = s.get("properties").and_then(Value::as_object) {
            for (k, v) in p {
                assert!(v.get("description").is_some(), "`{k}` undocumented");
            }
        }
        if let Some(o) = s.as_object() {
            o.values().for_each(described);
        }
    }
    described(&schema);

    let parsed: VerifySummary = serde_json::from_str(&text).expect("reads back");
    assert_eq!(serde_json::to_value(&parsed).unwrap(), json);
    assert_eq!(parsed, VerifySummary::from_report(&report));
    assert_eq!(parsed.schema, "crossdem.verify/1");
    assert_eq!(parsed.exit_code, 2);
    let alpha = &parsed.cases[0];
    assert_eq!(alpha.engines.len(), 2);
    assert_eq!(alpha.engines[1].source, STORED);
    assert_eq!(alpha.engines[1].wall_time_s, 2.5);
    assert_eq!(alpha.checks[1].verdict, report::Verdict::Fail);
    assert_eq!(alpha.checks[1].value, None);
    assert_eq!(json["cases"][0]["checks"][1]["verdict"], "fail");
    assert_eq!(json["cases"][0]["checks"][0]["verdict"], "pass");
    assert_eq!(parsed.cases[1].errors[0].engine, "liggghts");

    // Unknown fields are refused, at every level.
    let mut extra = json.clone();
    extra["cases"][0]["checks"][0]["margin"] = Value::from(1.0);
    assert!(serde_json::from_value::<VerifySummary>(extra).is_err());
    let mut extra = json.clone();
    extra["generated"] = Value::from("today");
    assert!(serde_json::from_value::<VerifySummary>(extra).is_err());
}

#[test]
fn html_is_self_contained_with_plots_and_verdicts() {
    let report = synthetic();
    let out = written(&report);
    let html = read(&out.dir, "report.html");
    assert!(html.starts_with("<!DOCTYPE html>"));
    let lower = html.to_lowercase();
    for attr in ["src=", "href="] {
        for (i, _) in lower.match_indices(attr) {
            let value = lower[i + attr.len()..].trim_start_matches(['"', '\'']);
            assert!(
                !value.starts_with("http:")
                    && !value.starts_with("https:")
                    && !value.starts_with("//"),
                "external resource at {}",
                &html[i..(i + 80).min(html.len())]
            );
        }
    }
    for forbidden in ["<script", "<link", "<img", "@import", "url("] {
        assert!(!lower.contains(forbidden), "{forbidden}");
    }
    assert!(html.matches("<svg").count() >= 6, "plots missing");
    for case in ["alpha", "beta"] {
        assert!(html.contains(&format!("<h2>{case} ")), "{case}");
    }
    // The failing check's row is styled as a failure.
    let row = html
        .split("<tr ")
        .find(|r| r.contains(">ball.z<") && r.contains("crossdem vs yade"))
        .expect("the failing check's row");
    assert!(
        row.starts_with("class=\"fail\"") && row.contains(">FAIL<"),
        "{row}"
    );
    assert!(html.contains("tr.fail td"), "FAIL styling");
    // Banner with the exit code and the engine error, escaped.
    assert!(html.contains("exit code 2"));
    assert!(html.contains("Lost atoms &lt;3&gt; &amp; more"));
    assert!(html.contains("Ball &amp; plane, &lt;synthetic&gt;"));
    assert!(!html.contains("<synthetic>"));
    assert!(html.contains("bound &lt;b&gt;&amp;amp; &quot;quoted&quot; it&#39;s &gt; 0"));
    assert!(!html.contains(TRICKY) && !html.contains('\u{1b}'));
    // Engines: version, dt, dt/critical, wall time.
    for s in ["yade-1.0", "1e-3", "0.0500", "2.500", STORED] {
        assert!(html.contains(s), "{s}");
    }
    // The difference plot draws the tolerance and where it first broke.
    assert!(html.contains("tolerance 1.00e-9"));
    assert!(html.contains("first exceeded"));
    assert!(html.len() < 3_000_000, "{} bytes", html.len());
}

#[test]
fn markdown_has_the_tables() {
    let report = synthetic();
    let out = written(&report);
    let md = read(&out.dir, "report.md");
    assert!(md.contains("# crossdem verify — ERROR"));
    assert!(md.contains("Exit code 2"));
    assert!(md.contains(
        "| verdict | metric | pair | source | value | reference | \\|Δ\\| | tolerance | of tol. | exceeded at [s] | reason |"
    ));
    assert!(md.contains(
        "| engine | source | version | dt [s] | dt/critical | wall time [s] | particle-steps/s |"
    ));
    assert!(md.contains("## alpha — FAIL") && md.contains("## beta — ERROR"));
    let fail = md
        .lines()
        .find(|l| l.starts_with("| **FAIL** | ball.z | crossdem vs yade |"))
        .expect("failing row");
    assert!(fail.contains("\\|Δ\\| ≤ 1e-9"), "{fail}");
    // Every table row has as many cells as its header.
    for block in md.split("\n\n") {
        let rows: Vec<&str> = block.lines().filter(|l| l.starts_with('|')).collect();
        if let Some(h) = rows.first() {
            let cells = |l: &str| l.replace("\\|", "").matches('|').count();
            assert!(rows.iter().all(|r| cells(r) == cells(h)), "{block}");
        }
    }
    // Texts are text: no markup gets through outside code blocks, which keep them verbatim.
    assert!(md.contains("bound &lt;b&gt;&amp;amp; \"quoted\" it's &gt; 0"));
    assert!(!md.contains("<b>"));
    assert!(md.contains("Lost atoms <3> & more") && !md.contains('\u{1b}'));
}

#[test]
fn reports_of_a_real_verify_run() {
    let tmp = tempfile::tempdir().unwrap();
    let opts = RunOptions {
        adapter: AdapterOptions {
            yade_python: Some("/nonexistent".into()),
            ..Default::default()
        },
        ..Default::default()
    };
    let report = verify::verify(
        &["drop-damped".into()],
        tmp.path(),
        &opts,
        &verify::default_references(),
        &[],
    )
    .unwrap();
    report::write_all(tmp.path(), &report).unwrap();
    for f in ["report.html", "report.md", "summary.json", "junit.xml"] {
        assert!(tmp.path().join(f).is_file(), "{f}");
    }
    let checks = report.checks().count();
    assert!(checks >= 5);
    let (tests, failures, errors) = check_junit(&read(tmp.path(), "junit.xml"));
    assert_eq!(tests, checks);
    assert_eq!(
        (failures, errors),
        (0, 0),
        "drop-damped is within tolerance"
    );
    let json: Value = serde_json::from_str(&read(tmp.path(), "summary.json")).unwrap();
    let schema = documented_schema();
    validate(&schema, &schema, &json, "$");
    let s: VerifySummary = serde_json::from_value(json).unwrap();
    assert_eq!(s.exit_code, 0);
    let yade = s.cases[0]
        .engines
        .iter()
        .find(|e| e.engine == "yade")
        .unwrap();
    assert!(yade.source.starts_with("stored"), "{}", yade.source);
    let html = read(tmp.path(), "report.html");
    assert!(html.contains("|Δ ball.z| vs yade") && html.contains("drop-damped"));
    assert!(html.len() < 3_000_000, "{} bytes", html.len());
}

/// Every compared pair gets its |Δ| plot, the core under YADE's conventions against YADE as
/// well as the core itself (the report once found a check's traces by parsing its pair, and
/// `crossdem@yade vs yade` had none); the test cases' times add up to their suite's; a check
/// `--engines` left out is listed with the engine it needed.
#[test]
fn every_compared_pair_has_its_difference_plot() {
    let mimic_id = EngineId::CrossdemAs(External::Yade);
    let core = engine(
        EngineId::Crossdem,
        Source::Live,
        trace(1000, 1e-3, 0.0),
        0.25,
    );
    let mimic = engine(mimic_id, Source::Live, trace(1000, 1e-3, 1e-12), 0.5);
    let yade = engine(YADE, stored(), decimated(trace(1000, 1e-3, 1e-12)), 1.0);
    let t = tolerance(column("ball.z", None), abs(1e-9), Some(YADE), "same law");
    let as_yade = Tolerance {
        of: mimic_id,
        ..t.clone()
    };
    let on_liggghts = Tolerance {
        against: Some(LIGGGHTS),
        ..t.clone()
    };
    let gamma = CaseResult {
        case: "gamma".into(),
        description: "three engines".into(),
        checks: vec![
            checked("gamma", &t, &core, &yade),
            checked("gamma", &as_yade, &mimic, &yade),
        ],
        engines: vec![core, mimic, yade],
        skipped: vec![verify::Skipped {
            tolerance: on_liggghts,
            missing: vec![LIGGGHTS],
        }],
        errors: vec![],
    };
    assert!(gamma.checks.iter().all(|k| k.pass), "{:?}", gamma.checks);
    let report = VerifyReport {
        crossdem_version: "0.1.0".into(),
        cases: vec![gamma],
    };
    let out = written(&report);
    let html = read(&out.dir, "report.html");
    for title in ["|Δ ball.z| vs yade", "|Δ ball.z| crossdem@yade vs yade"] {
        assert!(html.contains(title), "no plot `{title}`");
    }
    let xml = read(&out.dir, "junit.xml");
    let doc = roxmltree::Document::parse(&xml).unwrap();
    let time = |n: roxmltree::Node| -> f64 { n.attribute("time").unwrap().parse().unwrap() };
    let suite = doc
        .descendants()
        .find(|n| n.has_tag_name("testsuite"))
        .unwrap();
    let cases: Vec<f64> = suite
        .children()
        .filter(|n| n.has_tag_name("testcase"))
        .map(time)
        .collect();
    // The core's run is one check's, the mimic's the other's; the stored YADE run took none.
    assert_eq!(cases, vec![0.25, 0.5]);
    assert_eq!(time(suite), 0.75);
    let md = read(&out.dir, "report.md");
    assert!(
        md.contains("### Skipped")
            && md.contains("- crossdem vs liggghts · ball.z: needs liggghts"),
        "{md}"
    );
}
