//! The README against the code: tables generated from rollcore's definitions stay equal
//! to them.

/// The text of the README between `<!-- NAME: begin -->` and `<!-- NAME: end -->`.
fn readme_section(name: &str) -> String {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../README.md"))
        .expect("README.md");
    let begin = format!("<!-- {name}: begin -->\n");
    let end = format!("<!-- {name}: end -->");
    let a = readme
        .find(&begin)
        .unwrap_or_else(|| panic!("README.md has no {begin}"));
    let b = readme[a..]
        .find(&end)
        .unwrap_or_else(|| panic!("README.md has no {end}"));
    readme[a + begin.len()..a + b].to_string()
}

#[test]
fn the_readme_parameter_table_is_the_table_of_parameters() {
    let expected = rollcore::params::markdown_table();
    assert!(
        readme_section("parameters") == expected,
        "README.md's parameter table differs from crates/rollcore/src/study/params.rs; \
         put this between its markers:\n{expected}"
    );
}

#[test]
fn the_readme_column_dictionary_is_the_column_table() {
    let expected = rollcore::columns::markdown_table();
    assert!(
        readme_section("columns") == expected,
        "README.md's column dictionary differs from crates/rollcore/src/results/columns.rs; \
         put this between its markers:\n{expected}"
    );
}
