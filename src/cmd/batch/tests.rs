use super::aggregate::p95;
use super::plan::product;
use super::summary::csv_field;
use crate::overrides::{self, Setting};

#[test]
fn csv_fields_are_quoted_as_rfc_4180_says() {
    assert_eq!(csv_field("plain"), "plain");
    assert_eq!(csv_field("a,b"), "\"a,b\"");
    assert_eq!(csv_field("say \"hi\""), "\"say \"\"hi\"\"\"");
    assert_eq!(csv_field("two\nlines"), "\"two\nlines\"");
    assert_eq!(csv_field(""), "");
}

#[test]
fn p95_is_the_nearest_rank() {
    let xs: Vec<f64> = (1..=100).map(f64::from).collect();
    assert_eq!(p95(&xs), 95.0);
    assert_eq!(p95(&[3.0]), 3.0);
    assert_eq!(p95(&[1.0, 2.0]), 2.0);
}

#[test]
fn the_product_varies_the_first_key_slowest() {
    let specs = overrides::parse_specs(&["a=1,2".into(), "b=x,y,z".into()]).unwrap();
    let p = product(&specs);
    assert_eq!(p.len(), 6);
    let texts: Vec<String> = p
        .iter()
        .map(|c| {
            c.iter()
                .map(|s| s.text.clone())
                .collect::<Vec<_>>()
                .join("")
        })
        .collect();
    assert_eq!(texts, ["1x", "1y", "1z", "2x", "2y", "2z"]);
    assert_eq!(product(&[]), vec![Vec::<Setting>::new()]);
}
