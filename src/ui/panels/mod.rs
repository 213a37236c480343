//! The side panels, menus and windows of the app, one file each: menu bar, layers, painting
//! tools, undo history, label palette, selection actions, live IoU, journal recovery, the
//! unsaved-edits question and the evaluation window. Those that are structs draw the session
//! and return [`UiEvent`]s, which the app applies in one place; the rest are still methods on
//! `TourlabelApp`. The small widgets they share are here.

use egui::{Sense, Vec2};

use super::format::color32;
use super::pipeline::PipelinePanel;
use crate::annotate::LabelVisibility;
use crate::eval::IouRules;
use crate::labels::LabelId;
use crate::render::{ColorMode, NavigationMode, UpAxis};
use crate::session::LayerId;
use crate::ui::loader::FileLabelChoice;
use crate::ui::loader::LoadSource;
use crate::ui::paint::Tool;

mod close_question;
mod evaluation;
mod history;
mod iou;
mod label_question;
mod labels;
mod layers;
mod menu_bar;
mod recovery;
mod segments;
mod selection;
mod tools;

pub use close_question::{CloseAnswer, CloseQuestion, CloseQuestionWindow, CloseScope};
pub use evaluation::{EvaluationWindow, Table1View};
pub use history::HistoryPanel;
pub use iou::IouPanel;
pub use label_question::{LabelQuestionWindow, PendingQuestion};
pub use labels::LabelPalette;
pub use layers::LayersPanel;
pub use menu_bar::{AcceptKind, DialogPurpose, MenuBar};
pub use recovery::RecoveryWindow;
pub use segments::SegmentsPanel;
pub use selection::SelectionPanel;
pub use tools::ToolsPanel;

/// What a panel asks the app to do; the app applies them in one place
/// (`TourlabelApp::apply`), in the order they came.
#[derive(Debug, Clone, PartialEq)]
#[must_use]
pub enum UiEvent {
    /// Undo the selected layer's last edit.
    Undo,
    /// Redo the selected layer's last undone edit.
    Redo,
    /// Undo or redo until this many operations of the selected layer are applied.
    GoToHistory(usize),
    /// Take the journal's edits of an earlier session into this layer.
    AcceptRecovery(LayerId),
    /// Set this layer's journal of an earlier session aside (`.discarded`).
    DiscardRecovery(LayerId),
    /// Paint with this label from now on.
    PickLabel(LabelId),
    /// Show and select only these labels of the layer.
    SetVisibility(LayerId, LabelVisibility),
    /// Highlight this class's errors in the error view (`None`: all classes).
    Highlight(Option<LabelId>),
    /// Score every layer's live IoU with these rules.
    SetIouRules(IouRules),
    /// Open the evaluation window.
    ShowEvaluation,
    /// Ask for a tour folder to score as Table 1.
    ChooseTourToScore,
    /// Show or hide a layer in the views.
    SetLayerVisible(LayerId, bool),
    /// Edit this layer from now on.
    SelectLayer(LayerId),
    /// Close this layer (asking first when it has unsaved edits).
    CloseLayer(LayerId),
    /// Draw this layer in this colour mode.
    SetColorMode(LayerId, ColorMode),
    /// Cancel the background load at this index.
    CancelLoad(usize),
    /// Clear the messages list.
    DismissMessages,
    /// Switch to this painting tool.
    SetTool(Tool),
    /// Paint the selection with the active label (and clear it).
    FillSelection,
    /// Erase the selection's labels (and clear it).
    EraseSelection,
    /// Select nothing.
    ClearSelection,
    /// Paint the region-grow preview with the active label.
    ApplyGrowPreview,
    /// Add the region-grow preview to the selection.
    SelectGrowPreview,
    /// Drop the region-grow preview.
    DiscardGrowPreview,
    /// Show the selected layer's superpoints at this level (0: finest).
    SetSegmentLevel(usize),
    /// Colour the selected layer by its superpoints (or back by its own colours).
    ShowSegmentColors(bool),
    /// Compute the selected layer's superpoints (unless done or running).
    ComputeSuperpoints,
    /// Find the selected layer's planes.
    FindPlanes,
    /// Preview this plane of the selected layer in the view (`None`: no plane).
    HoverPlane(Option<usize>),
    /// Paint this plane of the selected layer with the active label.
    PaintPlane(usize),
    /// Open a file dialog for this purpose (`folder`: pick a folder).
    OpenDialog {
        purpose: DialogPurpose,
        folder: bool,
    },
    /// Start loading this source.
    Open(LoadSource),
    /// File > Quit (asking first when a layer has unsaved edits).
    Quit,
    /// Save the selected layer's ground truth.
    Save,
    /// Copy the selected layer's prediction into its ground truth.
    CopyPrediction,
    /// Accept the selected layer's prediction where `AcceptKind` says.
    AcceptPrediction(AcceptKind),
    /// Turn the main camera to this up axis.
    SetUpAxis(UpAxis),
    /// Navigate the views this way.
    SetNavigation(NavigationMode),
    /// Draw the camera frustums and path.
    ShowCameras(bool),
    /// Colour labels in this scheme.
    SetLabelColours(crate::labels::ColourScheme),
    /// Points drawn per layer while the camera moves.
    SetMotionPoints(usize),
    /// Draw points this large.
    SetPointSize(f32),
    /// Show 1, 2 or 4 viewports.
    SetViewportCount(usize),
    /// Link (or unlink) the viewports' cameras.
    LinkCameras(bool),
    /// Show the whole scene.
    Fit,
    /// Back to the last fitted view.
    ResetCamera,
    /// Open the first file waiting for the meaning of its label ids: with `choice` (remembered
    /// for the file when `remember`), or without its labels (`None`).
    AnswerLabelQuestion {
        choice: Option<FileLabelChoice>,
        remember: bool,
    },
    /// Do not open the first file waiting for the meaning of its label ids.
    CancelLabelQuestion,
    /// Select this layer and export it, so that its unsaved labels are kept.
    ExportToKeep(LayerId),
    /// The answer to the unsaved-edits question.
    AnswerClose(CloseAnswer),
}

/// The panels and windows that keep state of their own, owned by the app.
#[derive(Default)]
pub struct Panels {
    pub menu_bar: MenuBar,
    pub layers: LayersPanel,
    pub tools: ToolsPanel,
    pub selection: SelectionPanel,
    pub segments: SegmentsPanel,
    pub palette: LabelPalette,
    pub history: HistoryPanel,
    pub iou: IouPanel,
    pub recovery: RecoveryWindow,
    /// The tour pipeline window.
    pub pipeline: PipelinePanel,
    /// Files whose label ids need the user's word before they open.
    pub label_question: LabelQuestionWindow,
    /// The save / discard / cancel question about unsaved edits, while it is open.
    pub close_question: Option<CloseQuestion>,
    pub close_question_window: CloseQuestionWindow,
    pub evaluation: EvaluationWindow,
}

/// Object labels shown with a number key, in palette order (1-9 then 0); background has its own
/// key ([`super::app::BACKGROUND_KEY`], shown as "`").
fn key_hint(index: usize) -> Option<&'static str> {
    ["1", "2", "3", "4", "5", "6", "7", "8", "9", "0"]
        .get(index)
        .copied()
}

fn chip(ui: &mut egui::Ui, colour: [u8; 3], size: f32) -> egui::Response {
    let (rect, r) = ui.allocate_exact_size(Vec2::splat(size), Sense::click());
    ui.painter().rect_filled(rect, 2.0, color32(colour));
    r
}
