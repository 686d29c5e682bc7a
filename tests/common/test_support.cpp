#include "test_support.hpp"

#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>

namespace facetween::test {
namespace fs = std::filesystem;

fs::path shared_dir() {
    if (const char* env = std::getenv("FACETWEEN_SHARED"); env && *env)
        return env;
    return FACETWEEN_SHARED_DIR;
}
fs::path faces_dir() {
    return shared_dir() / "faces";
}
fs::path model_dir() {
    return shared_dir() / "models" / "sfm";
}

bool in_ci() {
    const char* ci = std::getenv("CI");
    return ci && std::string(ci) == "true";
}

TempDir::TempDir() {
    std::random_device rd;
    path_ = fs::temp_directory_path() /
            ("facetween-test-" + std::to_string(::getpid()) + "-" + std::to_string(rd()));
    fs::create_directories(path_);
}
TempDir::~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
}

namespace {
std::string slurp_fd(int fd) {
    std::string out;
    char buffer[4096];
    ssize_t n;
    while ((n = ::read(fd, buffer, sizeof buffer)) > 0)
        out.append(buffer, static_cast<std::size_t>(n));
    return out;
}
}  // namespace

CliResult run_cli(const std::vector<std::string>& args) {
    const char* cli = std::getenv("FACETWEEN_CLI");
    CliResult result;
    if (!cli || !*cli)
        cli = FACETWEEN_CLI_PATH;
    TempDir capture;
    const fs::path out_file = capture / "stdout", err_file = capture / "stderr";
    const pid_t pid = ::fork();
    if (pid == 0) {
        const int out = ::open(out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        const int err = ::open(err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
        ::dup2(out, 1);
        ::dup2(err, 2);
        const int null = ::open("/dev/null", O_RDONLY);
        ::dup2(null, 0);
        std::vector<char*> argv;
        argv.push_back(const_cast<char*>(cli));
        for (const auto& a : args)
            argv.push_back(const_cast<char*>(a.c_str()));
        argv.push_back(nullptr);
        ::execv(cli, argv.data());
        ::_exit(127);
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    result.out = read_bytes(out_file);
    result.err = read_bytes(err_file);
    // A sanitizer's report (or its own failure) in the child goes to the test's output, beside
    // the failure it causes (most often an unexpected exit code).
    if (result.err.find("Sanitizer") != std::string::npos ||
        result.err.find("runtime error:") != std::string::npos)
        std::cerr << "stderr of facetween " << (args.empty() ? "" : args[0]) << ":\n" << result.err;
    // The contract of every failure (exit codes 1 to 127; 128 + N is a signal): one line,
    // "facetween: error: ...", and nothing else on stderr. Verbose runs print their details.
    const bool verbose = std::any_of(args.begin(), args.end(), [](const std::string& a) {
        return a == "-v" || a == "--verbose";
    });
    if (result.exit_code == 7) {
        // `facetween batch` ran and some items failed: a line per failed item may come first,
        // and the last line is the error that sums them up.
        const std::size_t last = result.err.rfind('\n', result.err.size() - 2);
        const std::size_t start = last == std::string::npos ? 0 : last + 1;
        EXPECT_TRUE(!result.err.empty() && result.err.back() == '\n' &&
                    result.err.compare(start, 18, "facetween: error: ") == 0)
            << "exit code 7 must end with one error line on stderr; facetween printed:\n"
            << result.err;
    } else if (result.exit_code > 0 && result.exit_code < 128 && !verbose) {
        EXPECT_TRUE(result.err.rfind("facetween: error: ", 0) == 0 &&
                    result.err.find('\n') == result.err.size() - 1)
            << "exit code " << result.exit_code << " must come with exactly one error line on "
            << "stderr; facetween " << (args.empty() ? "" : args[0]) << " printed:\n"
            << result.err;
    }
    return result;
}

void expect_one_error_line(const CliResult& result, const std::string& needle) {
    ASSERT_FALSE(result.err.empty());
    EXPECT_EQ(result.err.rfind("facetween: error: ", 0), 0u) << result.err;
    EXPECT_EQ(result.err.find('\n'), result.err.size() - 1) << "more than one line: " << result.err;
    EXPECT_NE(result.err.find(needle), std::string::npos)
        << "no '" << needle << "' in: " << result.err;
}

ScopedEnv::ScopedEnv(const char* name, const std::string& value) : name_(name) {
    if (const char* old = std::getenv(name))
        old_ = old;
    ::setenv(name, value.c_str(), 1);
}

ScopedEnv::~ScopedEnv() {
    if (old_)
        ::setenv(name_, old_->c_str(), 1);
    else
        ::unsetenv(name_);
}

void write_bytes(const fs::path& path, const std::string& bytes) {
    std::ofstream(path, std::ios::binary) << bytes;
}

std::vector<std::string> listing(const fs::path& dir) {
    std::vector<std::string> names;
    for (const auto& entry : fs::directory_iterator(dir))
        names.push_back(entry.path().filename().string());
    std::sort(names.begin(), names.end());
    return names;
}

std::string read_bytes(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    std::ostringstream s;
    s << in.rdbuf();
    return s.str();
}

}  // namespace facetween::test
