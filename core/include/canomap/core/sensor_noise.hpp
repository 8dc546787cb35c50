// A colour camera's noise on its linear signal, shared by the generator's sensor model (what a
// rendered frame gets) and training's low-light captures (what a darker capture of it would get).
#pragma once

#include <cmath>
#include <utility>

namespace canomap {

// Typical ranges, drawn once per frame: the variance of shot noise per unit of linear signal,
// and the sigma of the signal-independent read noise (linear units, full scale 1).
inline constexpr std::pair<double, double> kSensorShotNoise{0.0002, 0.002}, kSensorReadNoise{0.001, 0.006};

// The noise sigma at linear signal s in [0, 1].
inline double sensorNoiseSigma(double s, double shot, double read) { return std::sqrt(shot * s + read * read); }

}  // namespace canomap
