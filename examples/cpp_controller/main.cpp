// Two robots' force controllers in one program, each behind the configure/update split of a
// real-time controller plugin: configure() may allocate (it builds the phforce::Controller),
// update() runs once per servo period and does not.
//
// Each controller is driven for a few hundred periods along a fixed joint trajectory (only
// additions, multiplications and divisions of doubles, so that a test can replay it exactly
// through the Python binding), and the program prints one JSON line per robot: its inputs, the
// status counts, and the final torque and sigma.
#include <algorithm>
#include <array>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <stdexcept>
#include <vector>

#include "phforce/controller.hpp"
#include "planar_elbow_model.h"
#include "ur5_model.h"

namespace {

class ForceControllerPlugin {
public:
    // Non-real-time: build the controller (allocates its work buffer) and set the start point.
    void configure(const phf_model *model, const std::vector<double> &q0, double force) {
        controller_ = std::make_unique<phforce::Controller>(model, PHF_ROBUST);
        n_ = controller_->n();
        m_ = controller_->m();
        if (static_cast<int>(q0.size()) != n_) throw std::runtime_error("q0 has the wrong size");
        std::copy(q0.begin(), q0.end(), q0_.begin());
        force_ = force;
        faults_ = limited_ = 0;
    }

    // Real-time: the inputs of period k, one phf_step, the torque into tau_. No allocation.
    int update(long k) noexcept {
        for (int i = 0; i < n_; ++i) {
            q_[i] = q0_[i] + 0.0005 * k * (i + 1) / 100.0;
            qdot_[i] = 0.005 * (i + 1) - 0.00001 * k;
        }
        for (int j = 0; j < m_; ++j) f_[j] = force_ + 0.001 * k;
        const int st = controller_->update(q_.data(), qdot_.data(), f_.data(),
                                           controller_->period(), tau_.data());
        if (st < 0) ++faults_;
        if (st > 0) ++limited_;
        return st;
    }

    void print(long steps) const {
        std::printf("{\"robot\": \"%s\", \"steps\": %ld, \"dt\": %.17g, \"force\": %.17g, ",
                    controller_->name(), steps, controller_->period(), force_);
        print_array("q0", q0_.data(), n_);
        std::printf(", \"faults\": %d, \"limited\": %d, ", faults_, limited_);
        print_array("tau", tau_.data(), n_);
        std::printf(", ");
        print_array("sigma", controller_->sigma(), m_);
        std::printf("}\n");
    }

private:
    static void print_array(const char *key, const double *v, int len) {
        std::printf("\"%s\": [", key);
        for (int i = 0; i < len; ++i) std::printf("%s%.17g", i ? ", " : "", v[i]);
        std::printf("]");
    }

    std::unique_ptr<phforce::Controller> controller_;
    int n_ = 0, m_ = 0, faults_ = 0, limited_ = 0;
    double force_ = 0.0;
    std::array<double, PHF_MAX_N> q0_{}, q_{}, qdot_{}, tau_{};
    std::array<double, PHF_MAX_M> f_{};
};

}  // namespace

int main(int argc, char **argv) {
    long steps = 300;
    if (argc > 1) steps = std::strtol(argv[1], nullptr, 10);
    if (steps <= 0) {
        std::fprintf(stderr, "usage: %s [STEPS > 0]\n", argv[0]);
        return 2;
    }
    try {
        ForceControllerPlugin elbow, ur5;
        // the specs' workspace.q_seed as start points
        elbow.configure(planar_elbow_model(), {0.3, 1.6}, 9.5);
        ur5.configure(ur5_model(), {0.0, -1.57, 1.57, -1.57, -1.57, 0.0}, 5.0);
        int worst = 0;
        for (long k = 0; k < steps; ++k) {  // both plugins in the same servo period
            const int a = elbow.update(k), b = ur5.update(k);
            if (a < worst) worst = a;
            if (b < worst) worst = b;
        }
        elbow.print(steps);
        ur5.print(steps);
        return worst < 0 ? 1 : 0;
    } catch (const std::exception &e) {
        std::fprintf(stderr, "cpp_controller: %s\n", e.what());
        return 1;
    }
}
