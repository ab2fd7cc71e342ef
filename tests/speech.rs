//! CRR's spoken cues: espeak-ng's voices at several rates recognised by pocketsphinx, audio
//! format handling, and the configuration's errors.

mod common;

use robotd::config::Config;
use robotd::hardware::sim::voice::{Voice, speak};
use robotd::perception::speech::{Recognizer, SpeechError, read_wav};

const CUES: [&str; 4] = ["wait", "go", "stop", "great"];

fn recognizer() -> Recognizer {
    Recognizer::new(&Config::builtin().perception.speech).unwrap()
}

#[test]
fn each_cue_is_recognised_from_several_voices_and_rates() {
    let rec = recognizer();
    let voices = ["en-us", "en", "en+f3", "en+m3", "en-gb-x-rp", "en+f2"];
    let rates = [120, 160, 200];
    let (mut ok, mut total) = (0, 0);
    let mut per_cue = [0usize; 4];
    for v in voices {
        for rate in rates {
            for (k, w) in CUES.iter().enumerate() {
                let voice = Voice {
                    name: v.into(),
                    rate,
                };
                let heard = rec.recognize(&speak(w, &voice).unwrap()).unwrap();
                total += 1;
                if heard.as_ref().map(|h| h.cue.as_str()) == Some(*w) {
                    ok += 1;
                    per_cue[k] += 1;
                } else {
                    eprintln!("{v} at {rate} wpm said '{w}', heard {heard:?}");
                }
            }
        }
    }
    eprintln!("{ok}/{total} cues recognised; per cue {per_cue:?}");
    assert!(ok as f64 >= 0.95 * total as f64, "{ok}/{total}");
    // Every cue, not only some, is recognised from most voices.
    assert!(per_cue.iter().all(|&n| n >= 15), "{per_cue:?}");
}

#[test]
fn silence_is_no_cue() {
    let rec = recognizer();
    assert_eq!(rec.recognize(&vec![0i16; 16_000]).unwrap(), None);
}

fn sox(args: &[&str]) {
    let ok = std::process::Command::new("sox")
        .args(args)
        .status()
        .unwrap()
        .success();
    assert!(ok, "sox {args:?}");
}

#[test]
fn stereo_audio_is_averaged_and_another_rate_is_refused_with_the_conversion() {
    let dir = common::scratch("speech-formats");
    let raw = dir.join("raw.wav");
    let ok = std::process::Command::new("espeak-ng")
        .args(["-v", "en-us", "-w", raw.to_str().unwrap(), "stop"])
        .status()
        .unwrap()
        .success();
    assert!(ok);
    let stereo = dir.join("stereo.wav");
    sox(&[
        raw.to_str().unwrap(),
        "-r",
        "16000",
        "-c",
        "2",
        stereo.to_str().unwrap(),
    ]);
    let heard = recognizer().recognize(&read_wav(&stereo).unwrap()).unwrap();
    assert_eq!(heard.map(|h| h.cue).as_deref(), Some("stop"));
    // espeak-ng writes 22050 Hz.
    let e = read_wav(&raw).unwrap_err();
    assert!(
        matches!(e, SpeechError::SampleRate { rate: 22050, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("sox"), "{e}");
    let e = read_wav(&dir.join("none.wav")).unwrap_err();
    assert!(matches!(e, SpeechError::Wav { .. }));
}

#[test]
fn a_word_missing_from_the_dictionary_or_a_missing_model_is_reported() {
    let mut c = Config::builtin().perception.speech;
    c.cues.push("zzxqv".into());
    let e = Recognizer::new(&c).err().unwrap();
    assert!(matches!(e, SpeechError::UnknownWord { .. }), "{e}");
    let mut c = Config::builtin().perception.speech;
    c.cues = vec!["go;".into()];
    assert!(matches!(
        Recognizer::new(&c).err().unwrap(),
        SpeechError::BadWord(_)
    ));
    let mut c = Config::builtin().perception.speech;
    c.hmm = "/nonexistent/en-us".into();
    let e = Recognizer::new(&c).err().unwrap();
    assert!(matches!(e, SpeechError::Model(_)), "{e}");
    // A directory that is not an acoustic model.
    c.hmm = std::env::temp_dir();
    let e = Recognizer::new(&c).err().unwrap();
    assert!(matches!(e, SpeechError::Model(_)), "{e}");
    assert!(e.to_string().contains("mdef"), "{e}");
    let mut c = Config::builtin().perception.speech;
    c.cues.clear();
    assert!(matches!(
        Recognizer::new(&c).err().unwrap(),
        SpeechError::NoCues
    ));
}

#[test]
fn robotd_hear_prints_the_cue_and_its_score() {
    let dir = common::scratch("speech-cli");
    let raw = dir.join("raw.wav");
    let wav = dir.join("great.wav");
    let ok = std::process::Command::new("espeak-ng")
        .args(["-w", raw.to_str().unwrap(), "great"])
        .status()
        .unwrap()
        .success();
    assert!(ok);
    sox(&[
        raw.to_str().unwrap(),
        "-r",
        "16000",
        "-c",
        "1",
        wav.to_str().unwrap(),
    ]);
    let data = common::repo();
    let (code, out, err) =
        common::run_robotd(data, &dir, &["hear", "--wav", wav.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.trim(), "great");
    let (code, out, _) = common::run_robotd(
        data,
        &dir,
        &["hear", "--wav", wav.to_str().unwrap(), "--json"],
    );
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["cue"], "great");
    assert!(v["score"].is_i64());
    // 22 kHz: bad input, exit 2, with the conversion command.
    let (code, _, err) = common::run_robotd(data, &dir, &["hear", "--wav", raw.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("16000 Hz") && err.contains("sox"), "{err}");
    // Silence: no cue, exit 1.
    let silent = dir.join("silent.wav");
    sox(&[
        "-n",
        "-r",
        "16000",
        "-c",
        "1",
        "-b",
        "16",
        silent.to_str().unwrap(),
        "trim",
        "0",
        "1",
    ]);
    let (code, _, err) =
        common::run_robotd(data, &dir, &["hear", "--wav", silent.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
}

#[test]
fn the_experiment_with_spoken_cues_matches_the_text_cue_path() {
    let dir = common::scratch("speech-experiment");
    let data = common::repo();
    let run = |extra: &[&str]| {
        let mut args = vec!["experiment", "crr-es1", "--responses", "10", "--json"];
        args.extend_from_slice(extra);
        let (code, out, err) = common::run_robotd(data, &dir, &args);
        assert_eq!(code, 0, "{err}");
        out
    };
    assert_eq!(run(&["--speech"]), run(&[]));
}

/// The auditory module of the CRR graph listens for the words its auditory command (AUC) names:
/// before any command it hears nothing, and the same spoken word is heard as itself only when
/// the command's grammar holds it.
#[test]
fn the_auditory_module_listens_for_the_words_its_command_names() {
    use robotd::clock::Schedule;
    use robotd::crr::auditory::{AUDITORY_SPEC, AuditoryNode};
    use robotd::msg::{AudioChunk, AuditoryCommand, Msg};
    use robotd::runtime::Harness;

    let said = speak("great", &Voice::default()).unwrap();
    // What the module hears of "great" after the commands `commands`, fed in 20 ms blocks and
    // then half a second of silence.
    // The module alone, started, its audio and command inputs queued.
    let auditory = || {
        let node = AuditoryNode::new(&Config::builtin().perception.speech).unwrap();
        let mut h = Harness::new(
            Box::new(node),
            AUDITORY_SPEC,
            Schedule::new(20_000, &[]),
            &[true, true],
        );
        h.start().unwrap();
        h
    };
    let hear = |commands: &[&[&str]]| -> Vec<String> {
        let mut h = auditory();
        for words in commands {
            let words = words.iter().map(|w| w.to_string()).collect();
            h.feed("command", Msg::AuditoryCommand(AuditoryCommand { words }))
                .unwrap();
        }
        let mut heard = Vec::new();
        let samples: Vec<i16> = said
            .iter()
            .copied()
            .chain(std::iter::repeat_n(0, 8000))
            .collect();
        for (k, block) in samples.chunks(320).enumerate() {
            let chunk = AudioChunk {
                stamp_us: k as u64 * 20_000,
                sample_rate_hz: 16_000,
                samples: block.to_vec(),
            };
            h.feed("audio", Msg::AudioChunk(chunk)).unwrap();
            let (_, out) = h.tick().unwrap();
            for (_, m) in out {
                if let Msg::HeardCue(c) = m {
                    heard.push(c.cue);
                }
            }
        }
        heard
    };
    assert_eq!(
        hear(&[]),
        Vec::<String>::new(),
        "no grammar before the first AUC"
    );
    assert_eq!(hear(&[&["great", "stop"]]), ["great"]);
    let closed = hear(&[&["wait", "go"]]);
    assert!(!closed.contains(&"great".to_string()), "{closed:?}");
    // A later command replaces the grammar.
    assert_eq!(hear(&[&["wait", "go"], &["stop", "great"]]), ["great"]);
    // A word the dictionary lacks is the command's error, named.
    let mut h = auditory();
    let words = vec!["go".to_string(), "qzxv".to_string()];
    h.feed("command", Msg::AuditoryCommand(AuditoryCommand { words }))
        .unwrap();
    let e = h.tick().unwrap_err().0;
    assert!(
        e.contains("AUC") && e.contains("'qzxv' is not in the dictionary"),
        "{e}"
    );
}
