#pragma once
// Wall-clock timing of the job's stages (private to pipeline).

#include <chrono>

namespace facetween::pipeline {

using Clock = std::chrono::steady_clock;

inline double ms_since(Clock::time_point start) {
    return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

/// Adds the time of a scope to a stage's total.
class StageTimer {
public:
    explicit StageTimer(double& total) : total_(total), start_(Clock::now()) {}
    ~StageTimer() { total_ += ms_since(start_); }
    StageTimer(const StageTimer&) = delete;
    StageTimer& operator=(const StageTimer&) = delete;

private:
    double& total_;
    Clock::time_point start_;
};

}  // namespace facetween::pipeline
