// phforce::Controller: a header-only RAII wrapper around phf_controller (C++17).
//
// The constructor sizes and allocates the work buffer (phf_work_size) and initialises the
// controller; update() only calls phf_step and allocates nothing. A Controller is neither
// copyable nor movable: the phf_controller holds pointers into the work buffer phf_init was
// given, and a copy would share it (hold a Controller in a std::unique_ptr to build it later).
#ifndef PHFORCE_CONTROLLER_HPP
#define PHFORCE_CONTROLLER_HPP

#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

#include "phforce.h"

namespace phforce {

class Controller {
public:
    Controller(const phf_model *model, phf_mode mode) : model_(model) {
        if (model == nullptr) throw std::invalid_argument("phforce::Controller: null model");
        const std::size_t bytes = phf_work_size(model);
        if (bytes == 0) {
            throw std::runtime_error(std::string("phforce::Controller: ") + model->name +
                                     ": model ABI differs from this runtime's (regenerate it)");
        }
        // doubles, so that the buffer is aligned for double as phf_init requires
        work_.resize((bytes + sizeof(double) - 1) / sizeof(double));
        const int st = phf_init(&c_, model, mode, work_.data(), work_.size() * sizeof(double));
        if (st != PHF_OK) {
            throw std::runtime_error(std::string("phforce::Controller: phf_init(") + model->name +
                                     ") failed with status " + std::to_string(st));
        }
    }

    Controller(const Controller &) = delete;
    Controller &operator=(const Controller &) = delete;
    Controller(Controller &&) = delete;
    Controller &operator=(Controller &&) = delete;
    ~Controller() = default;

    /// One servo step (phf_step): writes n torques to tau; returns PHF_OK, PHF_LIMIT_* flags
    /// (> 0) or a fault (< 0, the safe torque was written). Allocates nothing.
    int update(const double *q, const double *qdot, const double *f, double dt,
               double *tau) noexcept {
        return phf_step(&c_, q, qdot, f, dt, tau);
    }

    /// Back to sigma = 0, a fresh estimator and no previous torque.
    int reset() noexcept { return phf_reset(&c_); }

    int n() const noexcept { return model_->n; }
    int m() const noexcept { return model_->m; }
    double period() const noexcept { return model_->period_s; }
    const char *name() const noexcept { return model_->name; }
    const double *sigma() const noexcept { return phf_sigma(&c_); }
    phf_controller *get() noexcept { return &c_; }

private:
    const phf_model *model_;
    std::vector<double> work_;
    phf_controller c_{};
};

}  // namespace phforce

#endif  // PHFORCE_CONTROLLER_HPP
