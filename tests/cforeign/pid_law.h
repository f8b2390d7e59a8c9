/* The PI pitch law of fmus/controllers/pid.py (PidPitch with clamping anti-windup and the
 * rudder limits of limit_command), written independently in degrees, as a controller from
 * another tool would be. One step of the law over `dt` seconds; all angles in degrees.
 */
#ifndef PID_LAW_H
#define PID_LAW_H

typedef struct {
    double kp, ki, kd;          /* gains: deg/deg, 1/s, s */
    double max_deg, rate_dps;   /* rudder magnitude (deg) and rate (deg/s) limits */
    double integral;            /* the integral term, deg */
    double delta, unlimited;    /* rudder (positive nose up), deg, and before the limits */
} PidLaw;

static double pid_limit(double u, double previous, double dt, const PidLaw *p) {
    double step = p->rate_dps * dt;
    if (u < previous - step) u = previous - step;
    if (u > previous + step) u = previous + step;
    if (u < -p->max_deg) u = -p->max_deg;
    if (u > p->max_deg) u = p->max_deg;
    return u;
}

static void pid_reset(PidLaw *p) {
    p->integral = 0.0;
    p->delta = 0.0;
    p->unlimited = 0.0;
}

static void pid_step(PidLaw *p, double dt, double ref, double pitch, double rate) {
    double e = ref - pitch;
    double previous = p->delta;
    double increment = p->ki * e * dt;
    double rest = p->kp * e - p->kd * rate;
    double unlimited = rest + p->integral + increment;
    double output = pid_limit(unlimited, previous, dt, p);
    if (output == unlimited || (unlimited - output) * increment <= 0.0) {
        p->integral += increment;
        p->unlimited = unlimited;
        p->delta = output;
        return;
    }
    /* the increment pushes further into the limit: take only what reaches the limit */
    double target = output - rest;
    double grown = p->integral + increment;
    if (increment > 0.0) {
        double floor_ = p->integral > target ? p->integral : target;
        p->integral = grown < floor_ ? grown : floor_;
    } else {
        double ceil_ = p->integral < target ? p->integral : target;
        p->integral = grown > ceil_ ? grown : ceil_;
    }
    p->unlimited = rest + p->integral;
    p->delta = pid_limit(p->unlimited, previous, dt, p);
}

#endif
