#pragma once
// SIGINT, SIGTERM and SIGHUP in the command line: a stopped run leaves no half-written output.

#include "facetween/core/cancel.hpp"

namespace facetween::cli {

/// The cancel token of the command's job: the signal watcher cancels it (with the signal) on the
/// first signal, so a job given it stops at its next check point.
const CancelToken& interruption_token();

/// Blocks SIGINT, SIGTERM and SIGHUP in the calling thread (and so in every thread started
/// after it: call first thing in main) and handles them on a thread of their own with sigwait,
/// so no code runs in a signal handler. A signal the process was started with ignored (nohup,
/// a background job of a non-interactive shell) stays ignored.
///
/// On the first signal: interruption_token().cancel(signal) and io::interrupt_output(); when a job
/// has unfinished output, it stops at its next check point (a progress update, a file write, the
/// commit of OUT), its staged folder is removed as it unwinds, and main() exits with 128 + the
/// signal number. With nothing unfinished, or on a second signal, the process ends at once with
/// that code, after io::discard_output() removed what was being written.
void install_signal_watcher();

}  // namespace facetween::cli
