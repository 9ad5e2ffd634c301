#pragma once
// Subcommand registration. Each Add*Command adds one subcommand to `app` with its own
// options and callback. Callbacks throw tangle::InputError for bad input (exit 2) and other
// exceptions for runtime failures (exit 1).
#include <CLI/CLI.hpp>

namespace tangle::cli {

void AddGenerateCommand(CLI::App& app);
void AddRenderCommand(CLI::App& app);
void AddPerceiveCommand(CLI::App& app);
void AddEvaluateCommand(CLI::App& app);
void AddRunCommand(CLI::App& app);
void AddDatasetCommand(CLI::App& app);
void AddSweepCommand(CLI::App& app);
void AddBenchCommand(CLI::App& app);
void AddImportLeaoCommand(CLI::App& app);
void AddReportCommand(CLI::App& app);
void AddClearCommand(CLI::App& app);

}  // namespace tangle::cli
