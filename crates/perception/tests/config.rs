//! The vestibular configuration: TOML parsing, defaults, validation errors.

use washout_perception::{
    CanalParams, OtolithParams, PerceptionError, VestibularConfig, VestibularModel,
    VestibularModelKind,
};

fn parse(text: &str) -> Result<VestibularConfig, toml::de::Error> {
    toml::from_str(text)
}

const CUSTOM_TELBAN: &str = r#"
model = "custom"
[custom]
otolith_gain = 0.4
otolith_tau_lead_s = 10.0
otolith_tau_long_s = 5.0
otolith_tau_short_s = 0.016
canal_tau_long_s = [5.73, 5.73, 5.73]
canal_tau_adapt_s = 80.0
"#;

#[test]
fn empty_table_is_telban_cardullo_without_neural_lag() {
    let cfg = parse("").unwrap();
    assert_eq!(cfg, VestibularConfig::default());
    assert_eq!(cfg.model, VestibularModelKind::TelbanCardullo);
    let p = cfg.params().unwrap();
    assert_eq!(*p.otolith(0), OtolithParams::TELBAN_CARDULLO);
    assert_eq!(*p.canal(2), CanalParams::TELBAN_CARDULLO);
    assert_eq!(p.canal_tf(0).order(), 2);
    assert_eq!(p.otolith_tf(1).order(), 2);
}

#[test]
fn model_names_are_kebab_case() {
    for (name, kind) in [
        ("telban-cardullo", VestibularModelKind::TelbanCardullo),
        ("reid-nahon", VestibularModelKind::ReidNahon),
        ("young-meiry", VestibularModelKind::YoungMeiry),
    ] {
        let cfg = parse(&format!("model = \"{name}\"")).unwrap();
        assert_eq!(cfg.model, kind);
        assert_eq!(kind.to_string(), name);
        cfg.validate().unwrap();
    }
    assert!(parse("model = \"telban_cardullo\"").is_err());
    assert!(parse("model = \"TelbanCardullo\"").is_err());
}

#[test]
fn unknown_keys_are_refused() {
    let e = parse("model = \"reid-nahon\"\ncanal_lag = true").unwrap_err();
    assert!(e.to_string().contains("canal_lag"), "{e}");
    let text = format!("{CUSTOM_TELBAN}otolith_tau_extra_s = 1.0\n");
    assert!(parse(&text)
        .unwrap_err()
        .to_string()
        .contains("otolith_tau_extra_s"));
}

#[test]
fn reid_nahon_has_per_axis_canals_with_neural_lag() {
    let p = parse("model = \"reid-nahon\"").unwrap().params().unwrap();
    let tl: Vec<f64> = (0..3).map(|i| p.canal(i).tau_long_s).collect();
    assert_eq!(tl, vec![6.1, 5.3, 10.2]);
    for i in 0..3 {
        assert_eq!(p.canal(i).tau_adapt_s, 30.0);
        assert_eq!(p.canal(i).tau_neural_s, Some(0.1));
        assert_eq!(p.canal_tf(i).order(), 3);
    }
    assert_eq!(*p.otolith(1), OtolithParams::REID_NAHON);
}

#[test]
fn neural_lag_option() {
    let p = parse("canal_neural_lag = true").unwrap().params().unwrap();
    assert_eq!(p.canal(0).tau_neural_s, Some(0.005));
    assert_eq!(p.canal_tf(1).order(), 3);
    let p = parse("model = \"young-meiry\"\ncanal_neural_lag = true")
        .unwrap()
        .params()
        .unwrap();
    assert_eq!(p.canal(2).tau_neural_s, Some(0.005));
    let p = parse("canal_neural_lag = false").unwrap().params().unwrap();
    assert_eq!(p.canal(0).tau_neural_s, None);
    for model in ["reid-nahon", "custom"] {
        let text = if model == "custom" {
            format!("canal_neural_lag = true\n{CUSTOM_TELBAN}")
        } else {
            format!("model = \"{model}\"\ncanal_neural_lag = false")
        };
        let e = parse(&text).unwrap().validate().unwrap_err();
        assert!(
            matches!(e, PerceptionError::NeuralLagNotApplicable { .. }),
            "{e}"
        );
        assert!(e.to_string().contains(model), "{e}");
    }
}

#[test]
fn custom_with_telban_numbers_equals_telban() {
    let custom = parse(CUSTOM_TELBAN).unwrap().params().unwrap();
    let telban = VestibularConfig::default().params().unwrap();
    for i in 0..3 {
        assert_eq!(custom.otolith_tf(i), telban.otolith_tf(i));
        assert_eq!(custom.canal_tf(i), telban.canal_tf(i));
    }
    let text = format!("{CUSTOM_TELBAN}canal_tau_neural_s = 0.005\n");
    let lag = parse(&text).unwrap().params().unwrap();
    let telban_lag = parse("canal_neural_lag = true").unwrap().params().unwrap();
    assert_eq!(lag.canal_tf(2), telban_lag.canal_tf(2));
}

#[test]
fn custom_errors_name_field_and_value() {
    let cases = [
        (
            "otolith_tau_lead_s = 10.0",
            "otolith_tau_lead_s = -1.5",
            "custom.otolith_tau_lead_s",
            -1.5,
        ),
        (
            "otolith_gain = 0.4",
            "otolith_gain = 0.0",
            "custom.otolith_gain",
            0.0,
        ),
        (
            "otolith_tau_short_s = 0.016",
            "otolith_tau_short_s = inf",
            "custom.otolith_tau_short_s",
            f64::INFINITY,
        ),
        (
            "canal_tau_long_s = [5.73, 5.73, 5.73]",
            "canal_tau_long_s = [5.73, 5.73, -2.0]",
            "custom.canal_tau_long_s[2]",
            -2.0,
        ),
        (
            "canal_tau_adapt_s = 80.0",
            "canal_tau_adapt_s = -80.0",
            "custom.canal_tau_adapt_s",
            -80.0,
        ),
        (
            "canal_tau_adapt_s = 80.0",
            "canal_tau_adapt_s = 80.0\ncanal_tau_neural_s = 0.0",
            "custom.canal_tau_neural_s",
            0.0,
        ),
    ];
    for (from, to, field_name, value) in cases {
        let text = CUSTOM_TELBAN.replace(from, to);
        assert_ne!(text, CUSTOM_TELBAN);
        let cfg = parse(&text).unwrap();
        let e = cfg.validate().unwrap_err();
        match &e {
            PerceptionError::InvalidParameter { field, value: v } => {
                assert_eq!(field, field_name);
                assert_eq!(*v, value);
            }
            other => panic!("{to}: unexpected {other}"),
        }
        let msg = e.to_string();
        assert!(
            msg.contains(field_name) && msg.contains(&format!("{value}")),
            "{msg}"
        );
        assert!(VestibularModel::new(&cfg, 0.01).is_err());
    }
    // NaN (TOML `nan`) too.
    let cfg = parse(&CUSTOM_TELBAN.replace("otolith_tau_long_s = 5.0", "otolith_tau_long_s = nan"))
        .unwrap();
    assert!(cfg
        .validate()
        .unwrap_err()
        .to_string()
        .contains("custom.otolith_tau_long_s"));
}

#[test]
fn custom_table_must_match_model() {
    let e = parse("model = \"custom\"").unwrap().validate().unwrap_err();
    assert_eq!(e, PerceptionError::MissingCustom);
    let text = CUSTOM_TELBAN.replace("model = \"custom\"", "model = \"reid-nahon\"");
    let e = parse(&text).unwrap().validate().unwrap_err();
    assert_eq!(
        e,
        PerceptionError::UnexpectedCustom {
            model: VestibularModelKind::ReidNahon
        }
    );
    // A custom table missing a required key is a parse error naming it.
    let text = CUSTOM_TELBAN.replace("canal_tau_adapt_s = 80.0\n", "");
    assert!(parse(&text)
        .unwrap_err()
        .to_string()
        .contains("canal_tau_adapt_s"));
}

#[test]
fn published_param_sets_validate_and_bad_sets_do_not() {
    OtolithParams::YOUNG_MEIRY.validate("young-meiry").unwrap();
    // Young & Meiry in time-constant form: K = 0.114 / 0.285 = 0.4, τa = 13.16 s, τL = 5.263 s,
    // τS = 0.667 s (close to the Reid & Nahon set derived from it).
    let ym = OtolithParams::YOUNG_MEIRY;
    assert!((ym.gain - 0.4).abs() < 1e-12);
    assert!((ym.tau_lead_s - 13.158).abs() < 1e-3);
    assert!((ym.tau_long_s - 5.263).abs() < 1e-3);
    assert!((ym.tau_short_s - 0.6667).abs() < 1e-4);
    let bad = CanalParams {
        tau_long_s: f64::NAN,
        ..CanalParams::TELBAN_CARDULLO
    };
    let e = bad.transfer_function().unwrap_err();
    assert!(
        e.to_string().contains("canal.tau_long_s") && e.to_string().contains("NaN"),
        "{e}"
    );
}
