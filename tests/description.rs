//! modelDescription/ is the one source of both versions' descriptions:
//! - the packaged archives carry exactly what build.rs makes of the source (2.0: the text with its
//!   GUID; 3.0: the derivation of build/fmi3_xml.rs with its token);
//! - an edited variable description, run through the build script itself on a copy of the
//!   source, comes out in both shipped descriptions, and both identities (GUID, token) change;
//! - a source attribute the derivation cannot carry over stops the build instead of vanishing.

#[path = "../build/fmi3_xml.rs"]
mod fmi3_xml;
mod common;

use common::{fmu_path, ACTUATOR, CONTROLLER};
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;

fn source(id: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("modelDescription").join(format!("{id}.xml"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn shipped(fmu: &Path) -> String {
    let file = std::fs::File::open(fmu).unwrap_or_else(|e| panic!("{}: {e}", fmu.display()));
    let mut zip = zip::ZipArchive::new(file).unwrap();
    let mut text = String::new();
    zip.by_name("modelDescription.xml").unwrap().read_to_string(&mut text).unwrap();
    text
}

/// The value of the first `name="..."` attribute in `xml`.
fn attr<'a>(xml: &'a str, name: &str) -> &'a str {
    let key = format!(" {name}=\"");
    let start = xml.find(&key).unwrap_or_else(|| panic!("no {name} attribute")) + key.len();
    &xml[start..start + xml[start..].find('"').unwrap()]
}

/// The description attribute of variable `var` in a 2.0 or 3.0 description.
fn description_of<'a>(xml: &'a str, var: &str) -> &'a str {
    let at = xml.find(&format!(" name=\"{var}\"")).unwrap_or_else(|| panic!("no variable {var}"));
    attr(&xml[at..], "description")
}

#[test]
fn both_archives_are_renderings_of_the_one_source() {
    for id in [CONTROLLER, ACTUATOR] {
        let src = source(id).replace("@VERSION@", env!("CARGO_PKG_VERSION"));
        let xml2 = shipped(&fmu_path(id));
        assert_eq!(xml2, src.replace("@GUID@", attr(&xml2, "guid")), "{id}: 2.0 archive");
        let xml3 = shipped(&fmu_path(&format!("fmi3/{id}")));
        let derived = fmi3_xml::derive_fmi3(&src).unwrap();
        assert_eq!(xml3, derived.replace("@GUID@", attr(&xml3, "instantiationToken")), "{id}: 3.0 archive");
    }
}

/// The build script cargo compiled for this package (the newest, should there be several).
fn build_script() -> PathBuf {
    let profile_dir = std::env::current_exe().unwrap().parent().unwrap().parent().unwrap().to_path_buf();
    let build = profile_dir.join("build");
    let mut found: Vec<(std::time::SystemTime, PathBuf)> = std::fs::read_dir(&build)
        .unwrap_or_else(|e| panic!("{}: {e}", build.display()))
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("clutch-fmu-"))
        .map(|e| e.path().join("build-script-build"))
        .filter(|p| p.is_file())
        .map(|p| (p.metadata().unwrap().modified().unwrap(), p))
        .collect();
    found.sort();
    found.pop().unwrap_or_else(|| panic!("no clutch-fmu build script under {}", build.display())).1
}

/// Runs the build script on `root` (holding modelDescription/); returns (2.0, 3.0) text of `id`.
fn build(root: &Path, id: &str) -> (String, String) {
    let out = root.join("out");
    std::fs::create_dir_all(&out).unwrap();
    let status = Command::new(build_script())
        .env("CARGO_MANIFEST_DIR", root)
        .env("OUT_DIR", &out)
        .env("CARGO_PKG_VERSION", env!("CARGO_PKG_VERSION"))
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success(), "build script failed on {}", root.display());
    let read = |name: String| std::fs::read_to_string(out.join(name)).unwrap();
    (read(format!("{id}.xml")), read(format!("{id}.fmi3.xml")))
}

#[test]
fn a_changed_description_reaches_both_versions() {
    let copy = |edit: &dyn Fn(String) -> String| {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("modelDescription")).unwrap();
        for id in [CONTROLLER, ACTUATOR] {
            std::fs::write(dir.path().join("modelDescription").join(format!("{id}.xml")), edit(source(id))).unwrap();
        }
        dir
    };
    let original = copy(&|s| s);
    let (old2, old3) = build(original.path(), ACTUATOR);
    let old = description_of(&old2, "velocity").to_string();
    assert_eq!(description_of(&old3, "velocity"), old);
    let new = format!("{old} (edited)");
    let edited = copy(&|s: String| s.replacen(&format!("description=\"{old}\""), &format!("description=\"{new}\""), 1));
    let (new2, new3) = build(edited.path(), ACTUATOR);
    assert_eq!(description_of(&new2, "velocity"), new);
    assert_eq!(description_of(&new3, "velocity"), new);
    assert_ne!(attr(&new2, "guid"), attr(&old2, "guid"));
    assert_ne!(attr(&new3, "instantiationToken"), attr(&old3, "instantiationToken"));
    // and nothing else moved: the edit is the whole difference
    assert_eq!(new2.replace(attr(&new2, "guid"), "G").replace(&new, &old), old2.replace(attr(&old2, "guid"), "G"));
    let strip = |s: &str| s.replace(attr(s, "instantiationToken"), "T");
    assert_eq!(strip(&new3).replace(&new, &old), strip(&old3));
}

#[test]
fn an_attribute_without_a_3_0_mapping_stops_the_derivation() {
    let src = source(ACTUATOR);
    let odd = src.replacen("<ScalarVariable name=\"velocity\"", "<ScalarVariable clocks=\"1\" name=\"velocity\"", 1);
    assert_ne!(odd, src);
    let err = fmi3_xml::derive_fmi3(&odd).unwrap_err();
    assert!(err.contains("clocks"), "{err}");
    assert!(fmi3_xml::derive_fmi3(&src).is_ok());
}
