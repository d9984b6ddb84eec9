//! Issue 12: a scene runs nothing it did not ask for. Validation will refuse names that are not
//! identifiers; these tests bypass it on purpose (the validated `Setup`'s names are renamed to
//! hostile strings) to show that the generators are safe on their own: every name and the
//! scene's path reach a script or deck only through `crossdem::adapters::quote`.
//!
//! For each canonical scene and each hostile string:
//! (a) the LIGGGHTS deck, read as LIGGGHTS reads it (lines joined at a trailing `&`, comments
//!     cut at the first `#` outside quotes), is the benign deck command for command, and every
//!     other file (data file, meshes) is byte-identical: names live only in comments;
//! (b) the YADE script parses, and its syntax tree is the benign one once string constants are
//!     blanked: names live only in string literals and comments; `packing.csv` is identical;
//! (c) both engines run live on the hostile scene and give the benign run's numbers bit for
//!     bit, with the hostile names as column names; no marker file the strings would create if
//!     executed ever appears. The scene's own name is also made hostile (oblique-slide): it
//!     names the work directory too, so a string with a `/` may instead end in a clean error;
//!     the strings without one create their marker, if executed, in the work directory, which
//!     these runs keep and search.
//!
//! Live where the engines are installed; in CI (`CI` set) a missing engine fails the test,
//! elsewhere it is skipped loudly.

use crossdem::adapters::{liggghts, yade, AdapterOptions, Generated};
use crossdem::scene::{ResolvedSummary, Setup};
use crossdem::trace::Trace;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

mod common;
use common::in_ci;

/// Scene names without a `/` (a work directory can carry them), whose markers land in the
/// engine's working directory: the Python one builds its absolute path with `chr(47)`.
fn slash_free(marker: &Path) -> Vec<String> {
    let parts: Vec<String> = marker
        .join("name-py")
        .iter()
        .map(|c| format!("'{}'", c.to_string_lossy().replace('/', "")))
        .collect();
    vec![
        format!(
            "x' if __import__('os').system('touch '+chr(47).join([{}])) else 'x",
            parts.join(", ")
        ),
        "floor\nshell touch name-nl\n#".into(),
        "floor\n__import__('os').system('touch name-nl-py')\n#".into(),
        "q'''\"\"\"\\ & ${x} $(y) \r\u{2028} &".into(),
    ]
}

/// The hostile strings, each creating a file in `marker` if any engine executed it, and
/// whether it is also run live (the very long one is only generated).
fn hostile(marker: &Path) -> Vec<(String, bool)> {
    let m = marker.display();
    vec![
        // Python: closes the '…' literal and calls os.system.
        (
            format!("x' if __import__('os').system('touch {m}/py') else 'x"),
            true,
        ),
        // LIGGGHTS: a line of its own running `shell`.
        (format!("floor\nshell touch {m}/nl\n#"), true),
        // Every Python quote and escape at once.
        (
            format!("q'''\"\"\"\\'); __import__('os').system('touch {m}/tq') #\\\\\\"),
            true,
        ),
        // LIGGGHTS continuation: the next line joined into this one.
        (format!("shell touch {m}/amp &"), true),
        // Shell and LIGGGHTS substitution.
        (format!("$(touch {m}/dollar)${{x}}$x`touch {m}/tick`"), true),
        // NUL (LIGGGHTS glues the next line on), lone CR (a Python line break), Unicode line
        // breaks and a bidi override, each followed by a command.
        (
            format!(
                "c\0shell touch {m}/nul\r__import__('os').system('touch {m}/cr')\u{2028}\u{85}\u{202e}\nshell touch {m}/ctl\n"
            ),
            true,
        ),
        // An encoding declaration (line 1 of both headers carries the name and the path).
        (
            format!("coding: utf-7 +AAo-__import__('os').system('touch {m}/utf7')"),
            true,
        ),
        (format!("{}&\nshell touch {m}/long", "n'\\".repeat(40_000)), false),
    ]
}

/// The setup with every name and the path replaced by `h` (prefixed, so that names stay
/// distinct), as validation would never let through. The scene's own name only if asked.
fn renamed(setup: &Setup, h: &str, scene_name: bool) -> Setup {
    let mut s = setup.clone();
    if scene_name {
        s.name = h.to_string();
    }
    s.source = PathBuf::from(format!("/scenes/{h}.toml"));
    let mut map: HashMap<String, String> = HashMap::new();
    for (i, m) in s.materials.iter_mut().enumerate() {
        m.name = format!("m{i}:{h}");
    }
    for (i, sp) in s.spheres.iter_mut().enumerate() {
        if let Some(n) = &mut sp.name {
            let new = format!("s{i}:{h}");
            map.insert(n.clone(), new.clone());
            *n = new;
        }
    }
    for (i, p) in s.planes.iter_mut().enumerate() {
        let new = format!("p{i}:{h}");
        map.insert(p.name.clone(), new.clone());
        p.name = new;
    }
    for (i, t) in s.track.iter_mut().enumerate() {
        t.name = map
            .get(&t.name)
            .cloned()
            .unwrap_or_else(|| format!("t{i}:{h}"));
    }
    for (i, st) in s.stages.iter_mut().enumerate() {
        st.name = format!("st{i}:{h}");
    }
    let re = |n: &mut String| {
        if let Some(new) = map.get(n.as_str()) {
            *n = new.clone();
        }
    };
    match &mut s.summary {
        Some(ResolvedSummary::Drop { body, plane, .. })
        | Some(ResolvedSummary::Rolling { body, plane }) => {
            re(body);
            re(plane);
        }
        Some(ResolvedSummary::Stack { body }) => re(body),
        Some(ResolvedSummary::Impact { a, b }) | Some(ResolvedSummary::Collision { a, b, .. }) => {
            re(a);
            re(b);
        }
        Some(ResolvedSummary::Sweep { plane, mu, .. }) => {
            re(plane);
            for (n, _) in mu {
                re(n);
            }
        }
        Some(ResolvedSummary::Biaxial { .. }) | None => {}
    }
    s
}

/// The commands of a deck as LIGGGHTS' `Input` sees them: a physical line ends at `\n` only;
/// a NUL cuts the line there and the next one is read on after it (`fgets` + `strlen`); a line
/// whose last non-space character is `&` is joined with the next over the `&`; then the text
/// from the first `#` outside single or double quotes is dropped.
fn commands(deck: &str) -> Vec<String> {
    let c_space = |c: char| matches!(c, ' ' | '\t' | '\n' | '\u{b}' | '\u{c}' | '\r');
    let mut out = Vec::new();
    let mut pending = String::new();
    for physical in deck.split_inclusive('\n') {
        if let Some(i) = physical.find('\0') {
            pending.push_str(&physical[..i]);
            continue;
        }
        pending.push_str(physical);
        if !pending.ends_with('\n') {
            continue;
        }
        let kept = pending.trim_end_matches(c_space);
        if let Some(joined) = kept.strip_suffix('&') {
            pending = joined.to_string();
            continue;
        }
        let mut quote = None;
        let mut end = kept.len();
        for (i, c) in kept.char_indices() {
            if c == '#' && quote.is_none() {
                end = i;
                break;
            }
            if Some(c) == quote {
                quote = None;
            } else if quote.is_none() && (c == '"' || c == '\'') {
                quote = Some(c);
            }
        }
        out.push(kept[..end].to_string());
        pending.clear();
    }
    if !pending.is_empty() {
        out.push(pending);
    }
    out
}

fn files(g: &Generated) -> HashMap<&str, &str> {
    g.files
        .iter()
        .map(|(n, c)| (n.as_str(), c.as_str()))
        .collect()
}

/// Whether python3 parses both scripts to the same tree once every string constant is blanked
/// (read as bytes, so an encoding declaration would take effect as in a real run). `None`
/// where python3 is missing outside CI.
fn same_tree_but_strings(benign: &str, hostile: &str) -> Option<Result<(), String>> {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("benign.py"), dir.path().join("hostile.py"));
    std::fs::write(&a, benign).unwrap();
    std::fs::write(&b, hostile).unwrap();
    let program = "import ast, sys\n\
        def tree(path):\n\
        \x20   t = ast.parse(open(path, 'rb').read())\n\
        \x20   for n in ast.walk(t):\n\
        \x20       if isinstance(n, ast.Constant) and isinstance(n.value, str):\n\
        \x20           n.value = ''\n\
        \x20   return ast.dump(t)\n\
        sys.exit(0 if tree(sys.argv[1]) == tree(sys.argv[2]) else 3)\n";
    match std::process::Command::new("python3")
        .arg("-c")
        .arg(program)
        .arg(&a)
        .arg(&b)
        .output()
    {
        Err(e) => {
            assert!(!in_ci(), "CI must have python3: {e}");
            eprintln!("!!! python3 NOT FOUND: the YADE scripts were not parsed ({e})");
            None
        }
        Ok(o) if o.status.success() => Some(Ok(())),
        Ok(o) if o.status.code() == Some(3) => {
            Some(Err("the syntax trees differ beyond string constants".into()))
        }
        Ok(o) => Some(Err(format!(
            "python3 cannot parse it: {}",
            String::from_utf8_lossy(&o.stderr)
        ))),
    }
}

/// (a) and (b) for one hostile setup.
fn check_generated(label: &str, benign: &Setup, bad: &Setup) {
    let (lb, lh) = (
        liggghts::generate(benign).unwrap(),
        liggghts::generate(bad).unwrap(),
    );
    let (fb, fh) = (files(&lb), files(&lh));
    let mut names: Vec<&&str> = fb.keys().collect();
    names.sort();
    let mut hnames: Vec<&&str> = fh.keys().collect();
    hnames.sort();
    assert_eq!(names, hnames, "{label}: LIGGGHTS writes other files");
    for (name, text) in &fb {
        if *name == liggghts::DECK {
            let (cb, ch) = (commands(text), commands(fh[name]));
            assert_eq!(
                text.lines().count(),
                fh[name].lines().count(),
                "{label}: the deck has other lines"
            );
            for (i, (x, y)) in cb.iter().zip(&ch).enumerate() {
                assert_eq!(x, y, "{label}: deck command {} differs", i + 1);
            }
            assert_eq!(cb.len(), ch.len(), "{label}: the deck has other commands");
        } else {
            assert!(
                text == &fh[name],
                "{label}: {name} differs from the benign one"
            );
        }
    }
    let (yb, yh) = (
        yade::generate(benign).unwrap(),
        yade::generate(bad).unwrap(),
    );
    let (fb, fh) = (files(&yb), files(&yh));
    assert_eq!(fb.len(), fh.len(), "{label}: YADE writes other files");
    assert!(
        fb["packing.csv"] == fh["packing.csv"],
        "{label}: packing.csv carries a name"
    );
    assert!(!yh.main().contains('\0'), "{label}: NUL in the script");
    if let Some(r) = same_tree_but_strings(yb.main(), yh.main()) {
        r.unwrap_or_else(|e| panic!("{label}: YADE script: {e}"));
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Eng {
    Yade,
    Liggghts,
}

/// A live run; `None` (loudly) where the engine is not installed outside CI.
fn run(engine: Eng, setup: &Setup) -> Option<crossdem::error::Result<Trace>> {
    run_with(engine, setup, false).map(|r| r.map(|x| x.trace))
}

fn run_with(
    engine: Eng,
    setup: &Setup,
    keep: bool,
) -> Option<crossdem::error::Result<crossdem::adapters::ExternalRun>> {
    let opts = AdapterOptions {
        keep,
        ..AdapterOptions::from_env()
    };
    let r = match engine {
        Eng::Yade => yade::run(setup, &opts),
        Eng::Liggghts => liggghts::run(setup, &opts),
    };
    match r {
        Err(crossdem::Error::EngineMissing { engine, why }) => {
            assert!(!in_ci(), "CI must have {engine}: {why}");
            eprintln!("!!! {engine} NOT FOUND: hostile names not run live ({why})");
            None
        }
        r => Some(r),
    }
}

/// The two traces hold the same numbers bit for bit, column by column, and the hostile one
/// names its columns after the hostile names.
fn assert_same_numbers(label: &str, benign_setup: &Setup, bad_setup: &Setup, b: &Trace, h: &Trace) {
    let rename: HashMap<String, String> = crossdem::run::columns(benign_setup)
        .into_iter()
        .map(|c| c.0)
        .zip(crossdem::run::columns(bad_setup).into_iter().map(|c| c.0))
        .collect();
    let expected: Vec<&str> = b.names().iter().map(|n| rename[*n].as_str()).collect();
    assert_eq!(h.names(), expected, "{label}: column names");
    assert_eq!(b.len(), h.len(), "{label}: row counts differ");
    for (bn, hn) in b.names().iter().zip(h.names()) {
        let (x, y) = (b.get(bn).unwrap(), h.get(hn).unwrap());
        let same = x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits());
        assert!(same, "{label}: column `{bn}` differs from the benign run");
    }
}

fn markers(dir: &Path) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect()
}

fn check_scene(scene: &str, benign: Setup) {
    let marker = tempfile::tempdir().unwrap();
    let strings = hostile(marker.path());
    for (k, (h, _)) in strings.iter().enumerate() {
        check_generated(
            &format!("{scene} #{k}"),
            &benign,
            &renamed(&benign, h, true),
        );
    }
    for engine in [Eng::Yade, Eng::Liggghts] {
        let Some(base) = run(engine, &benign) else {
            continue;
        };
        let base = base.unwrap_or_else(|e| panic!("{scene}: benign {engine:?} run failed: {e}"));
        let mut live = 0;
        for (k, (h, is_live)) in strings.iter().enumerate() {
            if !is_live {
                continue;
            }
            let label = format!("{scene} #{k} {engine:?}");
            let bad = renamed(&benign, h, false);
            let trace = run(engine, &bad)
                .expect("found a moment ago")
                .unwrap_or_else(|e| panic!("{label}: the hostile run failed: {e}"));
            assert_same_numbers(&label, &benign, &bad, &base, &trace);
            live += 1;
        }
        // The scene's own name names the work directory: with a `/` a clean error is
        // acceptable; without one the run must complete, and its kept work directory must hold
        // exactly the files the generator and the engine write.
        if scene == "oblique-slide" {
            let named = strings
                .iter()
                .filter(|h| h.1)
                .map(|h| h.0.clone())
                .chain(slash_free(marker.path()));
            for (k, h) in named.enumerate() {
                let label = format!("{scene} name #{k} {engine:?}");
                let bad = renamed(&benign, &h, true);
                match run_with(engine, &bad, true).expect("found a moment ago") {
                    Ok(r) => {
                        let dir = r.workdir.clone().expect("kept");
                        let mut found: Vec<String> = std::fs::read_dir(&dir)
                            .unwrap()
                            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                            .filter(|n| n.starts_with("name-"))
                            .collect();
                        found.sort();
                        std::fs::remove_dir_all(&dir).unwrap();
                        assert!(found.is_empty(), "{label}: executed, created {found:?}");
                        assert_same_numbers(&label, &benign, &bad, &base, &r.trace);
                        live += 1;
                    }
                    Err(e) if h.contains('/') => eprintln!("{label}: refused cleanly: {e}"),
                    Err(e) => panic!("{label}: the hostile run failed: {e}"),
                }
            }
        }
        eprintln!(
            "{scene}: {live} hostile {engine:?} runs bit-identical to the benign run; markers: {}",
            markers(marker.path()).len()
        );
    }
    assert_eq!(
        markers(marker.path()),
        Vec::<PathBuf>::new(),
        "{scene}: a hostile name was executed"
    );
}

fn canonical(name: &str) -> Setup {
    crossdem::cases::load(name).unwrap()
}

#[test]
fn drop_damped() {
    let mut s = canonical("drop-damped");
    // A quarter of the run (the fall, the first impact and the rebound) keeps the nine YADE
    // runs short; the benign run is shortened alike.
    s.steps /= 4;
    check_scene("drop-damped", s);
}

#[test]
fn oblique_slide() {
    check_scene("oblique-slide", canonical("oblique-slide"));
}

#[test]
fn staged_specimen() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/staged.toml");
    check_scene("staged", crossdem::scene::load(&path).unwrap());
}

/// The deck reader above is LIGGGHTS' rule, not a string split: checked on the cases it exists
/// for.
#[test]
fn deck_reader_follows_liggghts() {
    assert_eq!(commands("a 1\n# c &\nb 2\n"), ["a 1", ""]);
    assert_eq!(commands("# x &  \nshell y\nz\n"), ["", "z"]);
    assert_eq!(commands("# x\0junk\nshell y\nz\n"), ["", "z"]);
    assert_eq!(commands("print \"a # b\" # c\n"), ["print \"a # b\" "]);
    assert_eq!(commands("fix a &\n  b\n"), ["fix a   b"]);
}
