//! File dialogs that never fail silently: the system dialog (rfd: the desktop portal, else
//! zenity) on a helper thread, and, where it cannot open, an in-app path field with completion
//! that says in the window why it is shown.

use std::path::{Path, PathBuf};
use std::sync::mpsc::{channel, Receiver, TryRecvError};
use std::time::{Duration, Instant};

use egui::{Color32, RichText};

/// A system dialog that answers "nothing chosen" sooner than this did not open: nobody cancels
/// a dialog that fast.
const FAILED_WITHIN: Duration = Duration::from_millis(400);
/// Completions listed under the path field.
const MAX_COMPLETIONS: usize = 12;

/// What is picked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PickKind {
    File,
    Files,
    Folder,
    Save,
}

/// One dialog: its title, what it picks, its file-type filter and a suggested file name.
#[derive(Debug, Clone, PartialEq)]
pub struct DialogRequest {
    pub title: String,
    pub kind: PickKind,
    /// (name, extensions without the dot).
    pub filter: Option<(String, Vec<String>)>,
    /// For saving: the suggested file name.
    pub file_name: Option<String>,
}

impl DialogRequest {
    pub fn new(title: impl Into<String>, kind: PickKind) -> Self {
        DialogRequest {
            title: title.into(),
            kind,
            filter: None,
            file_name: None,
        }
    }

    pub fn filter(mut self, name: &str, extensions: &[&str]) -> Self {
        self.filter = Some((
            name.into(),
            extensions.iter().map(|e| e.to_string()).collect(),
        ));
        self
    }

    pub fn file_name(mut self, name: impl Into<String>) -> Self {
        self.file_name = Some(name.into());
        self
    }

    /// Run the system dialog (blocking: call it on a helper thread).
    fn run_system(self) -> Vec<PathBuf> {
        let mut d = rfd::FileDialog::new().set_title(&self.title);
        if let Some((name, ext)) = &self.filter {
            d = d.add_filter(name, ext);
        }
        if let Some(name) = &self.file_name {
            d = d.set_file_name(name);
        }
        match self.kind {
            PickKind::File => d.pick_file().into_iter().collect(),
            PickKind::Files => d.pick_files().unwrap_or_default(),
            PickKind::Folder => d.pick_folder().into_iter().collect(),
            PickKind::Save => d.save_file().into_iter().collect(),
        }
    }
}

/// Whether the system dialog can open here, and if not, why. `TOURLABEL_FILE_DIALOG=app`
/// always uses the in-app field, `=system` always tries the system dialog.
pub fn system_dialog_status() -> Result<(), String> {
    match std::env::var("TOURLABEL_FILE_DIALOG").as_deref() {
        Ok("app") => return Err("TOURLABEL_FILE_DIALOG=app asks for the in-app field".into()),
        Ok("system") => return Ok(()),
        _ => {}
    }
    if !cfg!(target_os = "linux") {
        return Ok(());
    }
    // rfd asks the desktop portal over the session D-Bus, then falls back to zenity.
    let on_path = |name: &str| {
        std::env::var_os("PATH")
            .is_some_and(|paths| std::env::split_paths(&paths).any(|dir| dir.join(name).is_file()))
    };
    if std::env::var_os("DBUS_SESSION_BUS_ADDRESS").is_some() || on_path("zenity") {
        Ok(())
    } else {
        Err(
            "the system file dialog cannot open: no desktop portal (no D-Bus session) and no \
             zenity (apt-get install zenity, or xdg-desktop-portal-gtk)"
                .into(),
        )
    }
}

/// The in-app path field: a title, why it is shown, the typed path and its completions.
#[derive(Debug, Clone)]
pub struct PathPrompt {
    pub request: DialogRequest,
    /// Why the system dialog is not used.
    pub note: String,
    pub text: String,
    /// Why the typed path cannot be used, after a try.
    pub problem: Option<String>,
    focus_once: bool,
}

/// What the prompt's frame ended with.
#[derive(Debug, Clone, PartialEq)]
pub enum PromptOutcome {
    Open,
    Chosen(PathBuf),
    Cancelled,
}

impl PathPrompt {
    pub fn new(request: DialogRequest, note: String) -> Self {
        let start = std::env::current_dir()
            .map(|d| format!("{}/", d.display()))
            .unwrap_or_default();
        let text = match &request.file_name {
            Some(name) if request.kind == PickKind::Save => format!("{start}{name}"),
            _ => start,
        };
        PathPrompt {
            request,
            note,
            text,
            problem: None,
            focus_once: true,
        }
    }

    /// Whether `path` is what the request picks; `Err` says why not.
    pub fn check(&self, path: &Path) -> Result<(), String> {
        let shown = path.display();
        match self.request.kind {
            PickKind::File | PickKind::Files if path.is_file() => Ok(()),
            PickKind::File | PickKind::Files if path.is_dir() => {
                Err(format!("{shown} is a folder: pick a file"))
            }
            PickKind::Folder if path.is_dir() => Ok(()),
            PickKind::Folder if path.exists() => Err(format!("{shown} is not a folder")),
            PickKind::Save if path.is_dir() => Err(format!("{shown} is a folder: add a file name")),
            PickKind::Save => match path.parent() {
                Some(p) if p.as_os_str().is_empty() || p.is_dir() => Ok(()),
                _ => Err(format!("the folder of {shown} does not exist")),
            },
            _ => Err(format!("{shown} does not exist")),
        }
    }

    /// Try the typed path: chosen when it fits, else the problem is kept for the window.
    pub fn submit(&mut self) -> PromptOutcome {
        let path = expand_home(self.text.trim());
        match self.check(&path) {
            Ok(()) => PromptOutcome::Chosen(path),
            Err(e) => {
                self.problem = Some(e);
                PromptOutcome::Open
            }
        }
    }

    /// The prompt window for one frame.
    pub fn show(&mut self, ctx: &egui::Context) -> PromptOutcome {
        let mut outcome = PromptOutcome::Open;
        let folders_only = self.request.kind == PickKind::Folder;
        let mut open = true;
        egui::Window::new(&self.request.title)
            .id(egui::Id::unique("tourlabel path prompt"))
            .collapsible(false)
            .open(&mut open)
            .default_width(560.0)
            .anchor(egui::Align2::CENTER_TOP, [0.0, 80.0])
            .show(ctx, |ui| {
                ui.label(RichText::new(&self.note).color(Color32::from_rgb(220, 160, 40)));
                ui.label("Type or paste a path (Tab completes, Enter accepts):");
                let field = ui.add(
                    egui::TextEdit::singleline(&mut self.text)
                        .id(egui::Id::unique("tourlabel path prompt field"))
                        .desired_width(f32::INFINITY)
                        .lock_focus(true),
                );
                if self.focus_once {
                    field.request_focus();
                    self.focus_once = false;
                }
                if field.has_focus() && ui.input(|i| i.key_pressed(egui::Key::Tab)) {
                    if let Some(longer) = complete(&self.text, folders_only) {
                        self.text = longer;
                        move_cursor_to_end(ui.ctx(), field.id, &self.text);
                    }
                }
                if field.changed() {
                    self.problem = None;
                }
                let entered = field.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                for c in completions(&self.text, folders_only)
                    .into_iter()
                    .take(MAX_COMPLETIONS)
                {
                    if ui.small_button(&c).clicked() {
                        self.text = c;
                        self.problem = None;
                        move_cursor_to_end(ui.ctx(), field.id, &self.text);
                    }
                }
                if let Some(p) = &self.problem {
                    ui.label(RichText::new(p).color(Color32::from_rgb(230, 90, 90)));
                }
                ui.horizontal(|ui| {
                    let verb = match self.request.kind {
                        PickKind::Save => "Save",
                        PickKind::Folder => "Choose folder",
                        _ => "Open",
                    };
                    if ui.button(verb).clicked() || entered {
                        outcome = self.submit();
                    }
                    if ui.button("Cancel").clicked() {
                        outcome = PromptOutcome::Cancelled;
                    }
                });
            });
        if !open || ctx.input(|i| i.key_pressed(egui::Key::Escape)) {
            outcome = PromptOutcome::Cancelled;
        }
        outcome
    }
}

fn move_cursor_to_end(ctx: &egui::Context, id: egui::Id, text: &str) {
    if let Some(mut state) = egui::TextEdit::load_state(ctx, id) {
        let end = egui::text::CCursor::new(text.chars().count());
        state
            .cursor
            .set_char_range(Some(egui::text::CCursorRange::one(end)));
        state.store(ctx, id);
    }
}

/// `~/...` with the home folder.
fn expand_home(text: &str) -> PathBuf {
    match (text.strip_prefix("~/"), std::env::var_os("HOME")) {
        (Some(rest), Some(home)) => PathBuf::from(home).join(rest),
        _ => PathBuf::from(text),
    }
}

/// The entries of the typed path's folder whose names start with its last part, as full paths
/// (folders end with `/`), sorted; hidden entries only when the part starts with a dot.
pub fn completions(text: &str, folders_only: bool) -> Vec<String> {
    let (dir_text, prefix) = match text.rfind('/') {
        Some(i) => (&text[..=i], &text[i + 1..]),
        None => ("", text),
    };
    let dir = if dir_text.is_empty() {
        PathBuf::from(".")
    } else {
        expand_home(dir_text)
    };
    let Ok(entries) = std::fs::read_dir(&dir) else {
        return Vec::new();
    };
    let mut out: Vec<String> = entries
        .filter_map(Result::ok)
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            if !name.starts_with(prefix) || (name.starts_with('.') && !prefix.starts_with('.')) {
                return None;
            }
            let is_dir = e.path().is_dir();
            if folders_only && !is_dir {
                return None;
            }
            Some(format!("{dir_text}{name}{}", if is_dir { "/" } else { "" }))
        })
        .collect();
    out.sort();
    out
}

/// The longest common start of the completions, when it is longer than `text`.
pub fn complete(text: &str, folders_only: bool) -> Option<String> {
    let all = completions(text, folders_only);
    let first = all.first()?;
    let mut common = first.len();
    for c in &all[1..] {
        common = common.min(
            first
                .char_indices()
                .zip(c.chars())
                .take_while(|((_, a), b)| a == b)
                .last()
                .map_or(0, |((i, a), _)| i + a.len_utf8()),
        );
    }
    let longer = &first[..common];
    (longer.len() > text.len()).then(|| longer.to_string())
}

/// Where an open dialog is.
enum DialogState<P> {
    System {
        purpose: P,
        request: DialogRequest,
        /// The chosen paths and how long the dialog was open.
        rx: Receiver<(Vec<PathBuf>, Duration)>,
    },
    Prompt {
        purpose: P,
        prompt: Box<PathPrompt>,
    },
}

/// The one dialog of a window (the app's or the pipeline's), opened for a purpose `P`.
pub struct FileDialogs<P> {
    state: Option<DialogState<P>>,
    /// Whether the system dialog can open (checked once; tests set it).
    pub system: Result<(), String>,
}

impl<P> Default for FileDialogs<P> {
    fn default() -> Self {
        FileDialogs {
            state: None,
            system: system_dialog_status(),
        }
    }
}

impl<P: Copy> FileDialogs<P> {
    /// Open a dialog for `purpose` (a dialog already open is replaced).
    pub fn open(&mut self, purpose: P, request: DialogRequest) {
        self.state = Some(match &self.system {
            Ok(()) => {
                let (tx, rx) = channel();
                let r = request.clone();
                std::thread::spawn(move || {
                    let started = Instant::now();
                    let paths = r.run_system();
                    let _ = tx.send((paths, started.elapsed()));
                });
                DialogState::System {
                    purpose,
                    request,
                    rx,
                }
            }
            Err(why) => DialogState::Prompt {
                purpose,
                prompt: Box::new(PathPrompt::new(request, format!("{why}: using this field"))),
            },
        });
    }

    pub fn is_open(&self) -> bool {
        self.state.is_some()
    }

    /// The in-app prompt, while it is shown.
    pub fn prompt_mut(&mut self) -> Option<&mut PathPrompt> {
        match &mut self.state {
            Some(DialogState::Prompt { prompt, .. }) => Some(prompt),
            _ => None,
        }
    }

    /// Poll the system dialog or show the prompt; the purpose and the chosen paths when the
    /// dialog ended with a choice. A system dialog that ends at once with none is taken as one
    /// that could not open: the prompt replaces it, saying so.
    pub fn show(&mut self, ctx: &egui::Context) -> Option<(P, Vec<PathBuf>)> {
        match self.state.take()? {
            DialogState::System {
                purpose,
                request,
                rx,
            } => match rx.try_recv() {
                Err(TryRecvError::Empty) => {
                    self.state = Some(DialogState::System {
                        purpose,
                        request,
                        rx,
                    });
                    ctx.request_repaint_after(Duration::from_millis(100));
                    None
                }
                Ok((paths, _)) if !paths.is_empty() => Some((purpose, paths)),
                Ok((_, open_for)) if open_for < FAILED_WITHIN => {
                    self.state = Some(DialogState::Prompt {
                        purpose,
                        prompt: Box::new(PathPrompt::new(
                            request,
                            "the system file dialog closed at once without a choice, so it \
                             probably could not open (no desktop portal or zenity?): using this \
                             field"
                                .into(),
                        )),
                    });
                    None
                }
                Ok(_) => None,
                // The helper thread died (rfd panicked): say so in the window too.
                Err(TryRecvError::Disconnected) => {
                    self.state = Some(DialogState::Prompt {
                        purpose,
                        prompt: Box::new(PathPrompt::new(
                            request,
                            "the system file dialog failed: using this field".into(),
                        )),
                    });
                    None
                }
            },
            DialogState::Prompt {
                purpose,
                mut prompt,
            } => match prompt.show(ctx) {
                PromptOutcome::Open => {
                    self.state = Some(DialogState::Prompt { purpose, prompt });
                    None
                }
                PromptOutcome::Chosen(path) => Some((purpose, vec![path])),
                PromptOutcome::Cancelled => None,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn completions_list_the_folder_and_complete_the_common_start() {
        let tmp = tempfile::tempdir().unwrap();
        let d = tmp.path();
        std::fs::write(d.join("scan_a.ply"), b"").unwrap();
        std::fs::write(d.join("scan_b.ply"), b"").unwrap();
        std::fs::write(d.join(".hidden"), b"").unwrap();
        std::fs::create_dir(d.join("scans")).unwrap();
        let base = format!("{}/", d.display());
        let all = completions(&base, false);
        assert_eq!(
            all,
            vec![
                format!("{base}scan_a.ply"),
                format!("{base}scan_b.ply"),
                format!("{base}scans/")
            ]
        );
        assert_eq!(completions(&base, true), vec![format!("{base}scans/")]);
        assert_eq!(completions(&format!("{base}."), false).len(), 1);
        assert_eq!(
            complete(&format!("{base}sc"), false),
            Some(format!("{base}scan"))
        );
        assert_eq!(
            complete(&format!("{base}scan_a"), false),
            Some(format!("{base}scan_a.ply"))
        );
        assert_eq!(complete(&format!("{base}scan"), false), None);
        assert_eq!(complete(&format!("{base}zzz"), false), None);
        assert!(completions("/nonexistent-dir/x", false).is_empty());
    }

    #[test]
    fn the_prompt_says_why_a_path_does_not_fit() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("a.ply");
        std::fs::write(&file, b"").unwrap();
        let mut p = PathPrompt::new(DialogRequest::new("Open", PickKind::File), "test".into());
        p.text = tmp.path().display().to_string();
        assert_eq!(p.submit(), PromptOutcome::Open);
        assert!(p.problem.as_deref().unwrap().contains("is a folder"));
        p.text = file.display().to_string();
        assert_eq!(p.submit(), PromptOutcome::Chosen(file.clone()));

        let mut f = PathPrompt::new(DialogRequest::new("Folder", PickKind::Folder), "t".into());
        f.text = file.display().to_string();
        assert_eq!(f.submit(), PromptOutcome::Open);
        assert!(f.problem.as_deref().unwrap().contains("not a folder"));

        let mut s = PathPrompt::new(
            DialogRequest::new("Save", PickKind::Save).file_name("out.csv"),
            "t".into(),
        );
        assert!(s.text.ends_with("/out.csv"), "{}", s.text);
        s.text = tmp.path().join("new.csv").display().to_string();
        assert!(matches!(s.submit(), PromptOutcome::Chosen(_)));
        s.text = "/nonexistent-dir/new.csv".into();
        assert_eq!(s.submit(), PromptOutcome::Open);
        assert!(s.problem.as_deref().unwrap().contains("does not exist"));
    }
}
