#pragma once
// A facetween process in the background, for the tests that stop, kill or race it.

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <string>
#include <thread>
#include <vector>

extern char** environ;

namespace facetween::test {

/// The facetween binary CTest gives ($FACETWEEN_CLI), or empty.
inline std::filesystem::path cli_path() {
    const char* cli = std::getenv("FACETWEEN_CLI");
    return cli && *cli ? std::filesystem::path(cli) : std::filesystem::path();
}

/// A facetween process started in the background, stderr into a file.
class Child {
public:
    Child(const std::vector<std::string>& args, const std::filesystem::path& err_file) {
        const std::filesystem::path cli = cli_path();
        std::vector<char*> argv;
        argv.push_back(const_cast<char*>(cli.c_str()));
        for (const auto& a : args)
            argv.push_back(const_cast<char*>(a.c_str()));
        argv.push_back(nullptr);
        posix_spawn_file_actions_t actions;
        posix_spawn_file_actions_init(&actions);
        posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
        posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
        posix_spawn_file_actions_addopen(&actions, 2, err_file.c_str(),
                                         O_WRONLY | O_CREAT | O_TRUNC, 0644);
        // The child starts with default signal handling and nothing blocked, whatever the
        // test runner had.
        posix_spawnattr_t attr;
        posix_spawnattr_init(&attr);
        sigset_t none, defaults;
        sigemptyset(&none);
        sigemptyset(&defaults);
        for (const int s : {SIGINT, SIGTERM, SIGHUP})
            sigaddset(&defaults, s);
        posix_spawnattr_setsigmask(&attr, &none);
        posix_spawnattr_setsigdefault(&attr, &defaults);
        posix_spawnattr_setflags(&attr, POSIX_SPAWN_SETSIGMASK | POSIX_SPAWN_SETSIGDEF);
        spawn_error_ = posix_spawn(&pid_, cli.c_str(), &actions, &attr, argv.data(), environ);
        posix_spawn_file_actions_destroy(&actions);
        posix_spawnattr_destroy(&attr);
    }
    ~Child() {
        if (pid_ > 0 && !reaped_) {
            ::kill(pid_, SIGKILL);
            ::waitpid(pid_, nullptr, 0);
        }
    }
    Child(const Child&) = delete;
    Child& operator=(const Child&) = delete;

    bool started() const { return spawn_error_ == 0 && pid_ > 0; }
    pid_t pid() const { return pid_; }
    bool running() {
        if (reaped_)
            return false;
        const pid_t r = ::waitpid(pid_, &status_, WNOHANG);
        if (r == pid_)
            reaped_ = true;
        return !reaped_;
    }
    void signal(int s) { ::kill(pid_, s); }
    /// Waits for the end (at most `limit`, then SIGKILL) and returns the wait status.
    int wait(std::chrono::seconds limit = std::chrono::seconds(300)) {
        const auto end = std::chrono::steady_clock::now() + limit;
        while (running() && std::chrono::steady_clock::now() < end)
            std::this_thread::sleep_for(std::chrono::milliseconds(5));
        if (!reaped_) {
            ::kill(pid_, SIGKILL);
            ::waitpid(pid_, &status_, 0);
            reaped_ = true;
        }
        return status_;
    }

private:
    pid_t pid_ = -1;
    int spawn_error_ = -1;
    int status_ = 0;
    bool reaped_ = false;
};

/// Polls `condition` every 2 ms while `child` runs; true once it holds.
inline bool wait_for(Child& child, const std::function<bool()>& condition,
                     std::chrono::seconds limit = std::chrono::seconds(300)) {
    const auto end = std::chrono::steady_clock::now() + limit;
    while (std::chrono::steady_clock::now() < end) {
        if (condition())
            return true;
        if (!child.running())
            return false;
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return false;
}

}  // namespace facetween::test
