//! The robot's lessons: each task's demonstration learned into the procedural memory (iOA
//! section 2.2: "the robot constructs the ART structure by learning and memorizing the
//! inter-connectivity between situations and tasks"), as the paper's robot had learned its
//! tasks before the experiment.
//!
//! `robotd learn` gives the lessons on request; `robotd run` gives them once, on a state
//! directory that holds no procedural memory yet ([`teach_if_untaught`]), so that a robot on a
//! new machine arrives taught. A memory already there, whatever it holds, is never replaced:
//! one that does not load is refused by the run, with its file named.

use std::path::{Path, PathBuf};

use crate::memory::demo::load_demonstration;
use crate::memory::procedural::{LearnReport, ProceduralConfig, ProceduralMemory};
use crate::memory::store::{procedural_path, save_procedural};
use crate::paths::DataRoot;
use crate::task::{TaskError, available_tasks, load_task};

/// Why a lesson could not be given.
#[derive(Debug, thiserror::Error)]
pub enum LessonError {
    /// A task file that does not load.
    #[error(transparent)]
    Task(#[from] TaskError),
    /// A task named for learning that has no demonstration.
    #[error("task '{0}' has no demonstration (add demonstration = \"demos/{0}.csv\" to its file)")]
    NoDemonstration(String),
    /// A demonstration file that is missing or malformed (the message names the file and line).
    #[error("task '{task}': {message}")]
    Demonstration { task: String, message: String },
    /// A demonstration the memory cannot learn.
    #[error("task '{task}': {path}: {message}")]
    Learn {
        task: String,
        path: PathBuf,
        message: String,
    },
    /// The memory's settings are not a memory.
    #[error("[memory.procedural]: {0}")]
    Config(String),
}

/// One task learned: its name and what learning it did.
#[derive(Debug, Clone)]
pub struct Lesson {
    /// The task.
    pub task: String,
    /// What its demonstration committed and refined.
    pub report: LearnReport,
}

/// The tasks in `data` that have a demonstration, sorted. Every task file is read: one that
/// does not load is an error naming it, not a task quietly left out.
pub fn tasks_with_demonstrations(data: &DataRoot) -> Result<Vec<String>, LessonError> {
    let mut names = Vec::new();
    for n in available_tasks(&data.tasks()) {
        if load_task(&data.tasks(), &n)?.demonstration.is_some() {
            names.push(n);
        }
    }
    Ok(names)
}

/// Learns the demonstrations of `tasks`, in order, into `memory`. Every demonstration is read
/// before the first is learned, so that a missing or malformed one leaves `memory` as it was.
pub fn learn_demonstrations(
    data: &DataRoot,
    tasks: &[String],
    memory: &mut ProceduralMemory,
) -> Result<Vec<Lesson>, LessonError> {
    let mut demos = Vec::with_capacity(tasks.len());
    for name in tasks {
        let t = load_task(&data.tasks(), name)?;
        let path = t
            .demonstration
            .ok_or_else(|| LessonError::NoDemonstration(name.clone()))?;
        let demo = load_demonstration(&path).map_err(|message| LessonError::Demonstration {
            task: name.clone(),
            message,
        })?;
        demos.push((name, path, demo));
    }
    let mut learning = memory.clone();
    let mut lessons = Vec::with_capacity(demos.len());
    for (name, path, demo) in demos {
        let report = learning
            .learn(name, &demo)
            .map_err(|e| LessonError::Learn {
                task: name.clone(),
                path,
                message: e.to_string(),
            })?;
        lessons.push(Lesson {
            task: name.clone(),
            report,
        });
    }
    *memory = learning;
    Ok(lessons)
}

/// What a robot learned on its first run on a state directory.
#[derive(Debug, Clone)]
pub struct FirstLessons {
    /// The memory learned.
    pub memory: ProceduralMemory,
    /// Each task learned, in order.
    pub lessons: Vec<Lesson>,
    /// Where the memory was saved, or why it could not be (then it lives for this run only).
    pub saved: Result<PathBuf, String>,
}

impl FirstLessons {
    /// One line saying what was learned and where it was kept.
    pub fn describe(&self) -> String {
        let tasks: Vec<&str> = self.lessons.iter().map(|l| l.task.as_str()).collect();
        let learned = format!(
            "the robot had learned no task here, so it learned {} from {} demonstration{} ({})",
            if tasks.len() == 1 { "one" } else { "its tasks" },
            tasks.len(),
            if tasks.len() == 1 { "" } else { "s" },
            tasks.join(", ")
        );
        match &self.saved {
            Ok(path) => format!("{learned}; saved to {}", path.display()),
            Err(why) => format!(
                "{learned}; nothing could be saved ({why}), so it knows them for this run only"
            ),
        }
    }
}

/// Gives the lessons of every task with a demonstration when the state directory `state`
/// holds no procedural memory, and saves what was learned there; `None` when it holds one
/// (which is then loaded, and refused if it does not load, by the run). A state directory that
/// cannot be written still gets the memory, for this run: [`FirstLessons::saved`] says why it
/// was not kept. Nothing is written unless every demonstration was learned.
pub fn teach_if_untaught(
    data: &DataRoot,
    config: &ProceduralConfig,
    state: &Path,
) -> Result<Option<FirstLessons>, LessonError> {
    let path = procedural_path(state);
    // `symlink_metadata`: a dangling link or anything else at the path is a memory there that
    // the run will refuse, naming it, not an absent one to write over.
    if path.symlink_metadata().is_ok() {
        return Ok(None);
    }
    // Hold the directory from the check to the write, so that a `robotd learn` beside this run
    // is not overwritten. A directory that cannot be held cannot be written either: the
    // lessons are learned all the same, and the save below says why they were not kept.
    let held = crate::persist::DirLock::hold(state, crate::persist::WhenHeld::Wait);
    if held.is_ok() && path.symlink_metadata().is_ok() {
        return Ok(None);
    }
    let mut memory =
        ProceduralMemory::new(config).map_err(|e| LessonError::Config(e.to_string()))?;
    let tasks = tasks_with_demonstrations(data)?;
    let lessons = learn_demonstrations(data, &tasks, &mut memory)?;
    let saved = match &held {
        Ok(_) => save_procedural(state, &memory),
        Err(e) => Err(format!("{}: {e}", state.display())),
    };
    Ok(Some(FirstLessons {
        memory,
        lessons,
        saved,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data() -> DataRoot {
        DataRoot::at(env!("CARGO_MANIFEST_DIR"))
    }

    fn config() -> ProceduralConfig {
        crate::config::Config::builtin().memory.procedural
    }

    #[test]
    fn an_empty_state_directory_is_taught_every_task_once() {
        let dir = tempdir("lessons-empty");
        let first = teach_if_untaught(&data(), &config(), &dir)
            .unwrap()
            .expect("an empty directory is taught");
        let tasks: Vec<&str> = first.lessons.iter().map(|l| l.task.as_str()).collect();
        assert!(tasks.contains(&"pour"), "{tasks:?}");
        assert_eq!(tasks.len(), first.memory.tasks().len(), "{tasks:?}");
        assert_eq!(first.saved.as_ref().unwrap(), &procedural_path(&dir));
        assert!(
            first.describe().contains("saved to"),
            "{}",
            first.describe()
        );
        // Taught once: the next run finds the memory and teaches nothing.
        assert!(
            teach_if_untaught(&data(), &config(), &dir)
                .unwrap()
                .is_none()
        );
    }

    #[test]
    fn a_memory_already_there_is_never_replaced_even_when_it_does_not_load() {
        let dir = tempdir("lessons-corrupt");
        let path = procedural_path(&dir);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, b"{ not a memory").unwrap();
        assert!(
            teach_if_untaught(&data(), &config(), &dir)
                .unwrap()
                .is_none()
        );
        assert_eq!(std::fs::read(&path).unwrap(), b"{ not a memory");
    }

    #[test]
    fn a_state_directory_that_cannot_be_written_is_taught_for_the_run_and_says_why() {
        let dir = tempdir("lessons-unwritable");
        // A directory under a regular file cannot be made, whoever runs the test.
        let file = dir.join("a-file");
        std::fs::write(&file, b"").unwrap();
        let state = file.join("state");
        let first = teach_if_untaught(&data(), &config(), &state)
            .unwrap()
            .expect("taught in memory");
        assert!(!first.memory.tasks().is_empty());
        let why = first.saved.as_ref().unwrap_err();
        assert!(why.contains("a-file"), "{why}");
        assert!(first.describe().contains("for this run only"));
    }

    #[test]
    fn a_malformed_demonstration_names_its_task_and_file_and_leaves_the_memory_as_it_was() {
        let root = tempdir("lessons-malformed");
        for d in ["tasks", "tasks/demos"] {
            std::fs::create_dir_all(root.join(d)).unwrap();
        }
        let src = data();
        for t in ["pour", "toast"] {
            std::fs::copy(
                src.tasks().join(format!("{t}.toml")),
                root.join(format!("tasks/{t}.toml")),
            )
            .unwrap();
        }
        std::fs::copy(
            src.tasks().join("demos/pour.csv"),
            root.join("tasks/demos/pour.csv"),
        )
        .unwrap();
        std::fs::write(
            root.join("tasks/demos/toast.csv"),
            "t,moving,aimed,dx,dy,dz,roll,pitch,yaw,action\n0,bread,toaster,0,0,x,0,0,0,grasp\n",
        )
        .unwrap();
        let data = DataRoot::at(&root);
        let state = root.join("state");
        let e = teach_if_untaught(&data, &config(), &state).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("task 'toast'") && msg.contains("toast.csv:2"),
            "{msg}"
        );
        assert!(
            !procedural_path(&state).exists(),
            "nothing written half-way"
        );
        // A missing one, the same.
        std::fs::remove_file(root.join("tasks/demos/toast.csv")).unwrap();
        let msg = teach_if_untaught(&data, &config(), &state)
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("task 'toast'") && msg.contains("toast.csv"),
            "{msg}"
        );
        assert!(!procedural_path(&state).exists());
    }

    fn tempdir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("robotd-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }
}
