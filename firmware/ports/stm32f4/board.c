/*
 * board.c - the STM32F405 port: clocks, USART1 (PA9/PA10, 1 Mbaud), TIM3 in encoder mode
 * (PA6/PA7), DAC1 set-point (PA4), amplifier enable (PB0, pulled down in hardware), e-stop input
 * (PB1, high = pressed or loop open), SysTick as the tick, IWDG, and main().
 *
 * Built with -DCR_QEMU=1 for QEMU's netduinoplus2: QEMU 7.2 models neither the RCC, GPIO, DAC,
 * IWDG nor the timers' encoder mode, so that build skips the clock start-up, reads a test-only
 * plant (a prescribed shaft motion) instead of TIM3, and takes the measured current to be the
 * set-point. Everything else (USART1, SysTick, the core) is the same code.
 */
#include <math.h>
#include <string.h>

#include "../../core/firmware.h"
#include "regs.h"

/* The tick (render) rate. benchmarks/firmware.py measures the worst step at about 4500
 * Cortex-M4 instructions (~27 us at 168 MHz): 10 kHz would leave 73 % of the period, short of
 * the 90 % headroom rule, which holds up to 3.7 kHz. 2 kHz is the fastest rate that keeps it
 * with a whole number of ticks per 1 kHz sample. Build with -DCR_TICK_HZ=10000u to trade
 * headroom for rate. */
#ifndef CR_TICK_HZ
#define CR_TICK_HZ 2000u
#endif
#define TX_CAP 2048u
#define RX_CAP 512u

struct cr_board {
    uint32_t core_hz;
    int32_t encoder_high;   /* software extension of TIM3's 16-bit counter */
    uint16_t encoder_last;
    float setpoint;
    bool enabled;
    volatile uint32_t rx_head, rx_tail;
    uint8_t rx[RX_CAP];
    volatile uint32_t tx_head, tx_tail;
    uint8_t tx[TX_CAP];
};

static cr_board board;
static cr_fw fw;

static const cr_config config = {
    .device_id = "re35-dummy",
    .counts_per_rev = 2000u,
    .gear_ratio = 86.0f,
    .current_limit = 1.5f,
    .watchdog_ms = 20u,
    .tick_hz = CR_TICK_HZ,
    .sample_hz = 1000u,
    .max_protocol = 2u,
    .capabilities = CR_CAP_IWDG,
};

/* DAC scaling: 0..4095 over 0..3.3 V, an external stage maps it to +-10 V; mid-scale is 0 A.
 * The ADS 50/5 takes 0.5 A per volt of set value. */
#define DAC_MID 2048.0f
#define AMPLIFIER_A_PER_V 0.5f
#define STAGE_V_PER_CODE (20.0f / 4096.0f)

static uint32_t primask_save(void)
{
    uint32_t v;
    __asm volatile("mrs %0, primask\n cpsid i" : "=r"(v)::"memory");
    return v;
}

static void primask_restore(uint32_t v) { __asm volatile("msr primask, %0" ::"r"(v) : "memory"); }

static uint32_t critical_state;

void hal_critical_enter(cr_board *b)
{
    (void)b;
    critical_state = primask_save();
}

void hal_critical_exit(cr_board *b)
{
    (void)b;
    primask_restore(critical_state);
}

#ifndef CR_BENCH
#define CR_BENCH 0
#endif
#if CR_BENCH && !CR_QEMU
#error "the step benchmark runs in QEMU (CR_QEMU=1)"
#endif

#if CR_QEMU
/* Test-only plant: the shaft follows 0.75 + 0.6 sin(2 pi 0.5 t) rad, an ideal amplifier. */
int32_t hal_encoder_count(cr_board *b)
{
    (void)b;
    float t = (float)fw.time_us * 1e-6f;
    float phi = 0.75f + 0.6f * sinf(6.28318530717959f * 0.5f * t);
    float counts_per_rad = (float)config.counts_per_rev * config.gear_ratio / 6.28318530717959f;
    return (int32_t)lrintf(phi * counts_per_rad);
}

float hal_measured_current(cr_board *b) { return b->enabled ? b->setpoint : 0.0f; }
#else
int32_t hal_encoder_count(cr_board *b)
{
    uint16_t now = (uint16_t)TIM3_CNT;
    b->encoder_high += (int16_t)(uint16_t)(now - b->encoder_last);
    b->encoder_last = now;
    return b->encoder_high;
}

float hal_measured_current(cr_board *b)
{
    (void)b;
    return 0.0f; /* the ADS 50/5 current monitor is not wired in this port */
}
#endif

void hal_set_current(cr_board *b, float current_a)
{
    b->setpoint = current_a;
    float code = DAC_MID + current_a / (AMPLIFIER_A_PER_V * STAGE_V_PER_CODE);
    code = code < 0.0f ? 0.0f : (code > 4095.0f ? 4095.0f : code);
    DAC_DHR12R1 = (uint32_t)code;
}

void hal_set_output_enable(cr_board *b, bool enable)
{
    b->enabled = enable;
    GPIO_BSRR(GPIOB_BASE) = enable ? (1u << 0) : (1u << (0 + 16));
}

bool hal_estop_input(cr_board *b)
{
    (void)b;
    return (GPIO_IDR(GPIOB_BASE) & (1u << 1)) != 0;
}

size_t hal_uart_read(cr_board *b, uint8_t *buf, size_t cap)
{
    size_t n = 0;
    while (n < cap && b->rx_tail != b->rx_head) {
        buf[n++] = b->rx[b->rx_tail];
        b->rx_tail = (b->rx_tail + 1u) % RX_CAP;
    }
    return n;
}

size_t hal_uart_write(cr_board *b, const uint8_t *buf, size_t n)
{
    uint32_t used = (b->tx_head + TX_CAP - b->tx_tail) % TX_CAP;
    if (n > TX_CAP - 1u - used) {
        return 0; /* the whole frame or nothing */
    }
    size_t k = 0;
    for (; k < n; k++) {
        uint32_t next = (b->tx_head + 1u) % TX_CAP;
        if (next == b->tx_tail) {
            break;
        }
        b->tx[b->tx_head] = buf[k];
        b->tx_head = next;
    }
    return k;
}

void hal_watchdog_kick(cr_board *b)
{
    (void)b;
    IWDG_KR = 0xAAAAu;
}

void SysTick_Handler(void);
void USART1_IRQHandler(void);

void SysTick_Handler(void) { cr_fw_tick(&fw); }

void USART1_IRQHandler(void)
{
    uint32_t sr = USART_SR;
    if (sr & (USART_SR_RXNE | USART_SR_ORE)) {
        uint8_t byte = (uint8_t)USART_DR; /* reading DR clears RXNE and ORE */
        uint32_t next = (board.rx_head + 1u) % RX_CAP;
        if (next != board.rx_tail) {
            board.rx[board.rx_head] = byte;
            board.rx_head = next;
        }
    }
}

static void clocks(void)
{
#if !CR_QEMU
    /* HSE 8 MHz -> PLL 168 MHz (M=8, N=336, P=2, Q=7); APB1 42 MHz, APB2 84 MHz. If the
     * crystal does not start within the bound, stay on HSI (16 MHz) at the same tick rate. */
    RCC_CR |= RCC_CR_HSEON;
    for (uint32_t i = 0; i < 100000u && !(RCC_CR & RCC_CR_HSERDY); i++) {
    }
    if (RCC_CR & RCC_CR_HSERDY) {
        RCC_PLLCFGR = 8u | (336u << 6) | (0u << 16) | (1u << 22) | (7u << 24);
        RCC_CR |= RCC_CR_PLLON;
        for (uint32_t i = 0; i < 100000u && !(RCC_CR & RCC_CR_PLLRDY); i++) {
        }
        if (RCC_CR & RCC_CR_PLLRDY) {
            FLASH_ACR = 5u | (1u << 8) | (1u << 9) | (1u << 10); /* 5 wait states, caches */
            RCC_CFGR = (5u << 10) | (4u << 13) | 2u;          /* APB1 /4, APB2 /2, PLL */
            board.core_hz = 168000000u;
            return;
        }
    }
    board.core_hz = 16000000u;
#else
    board.core_hz = 168000000u; /* QEMU's netduinoplus2 runs its SysTick at 168 MHz */
#endif
}

static void peripherals(void)
{
    RCC_AHB1ENR |= (1u << 0) | (1u << 1);            /* GPIOA, GPIOB */
    RCC_APB1ENR |= (1u << 1) | (1u << 29);           /* TIM3, DAC */
    RCC_APB2ENR |= (1u << 4);                        /* USART1 */
    /* PB0 output (enable, driven low first), PB1 input with pull-up (e-stop loop). */
    GPIO_BSRR(GPIOB_BASE) = 1u << 16;
    GPIO_MODER(GPIOB_BASE) = (GPIO_MODER(GPIOB_BASE) & ~0xFu) | 0x1u;
    GPIO_PUPDR(GPIOB_BASE) = (GPIO_PUPDR(GPIOB_BASE) & ~0xCu) | 0x4u;
    /* PA4 analog (DAC), PA6/PA7 AF2 (TIM3 CH1/CH2), PA9/PA10 AF7 (USART1). */
    uint32_t moder = GPIO_MODER(GPIOA_BASE);
    moder &= ~((3u << 8) | (3u << 12) | (3u << 14) | (3u << 18) | (3u << 20));
    moder |= (3u << 8) | (2u << 12) | (2u << 14) | (2u << 18) | (2u << 20);
    GPIO_MODER(GPIOA_BASE) = moder;
    GPIO_AFRL(GPIOA_BASE) = (GPIO_AFRL(GPIOA_BASE) & ~0xFF000000u) | 0x22000000u;
    GPIO_AFRH(GPIOA_BASE) = (GPIO_AFRH(GPIOA_BASE) & ~0xFF0u) | 0x770u;
    /* DAC: channel 1 on, mid-scale (0 A) before anything can enable the amplifier. */
    DAC_DHR12R1 = 2048u;
    DAC_CR = 1u;
    /* TIM3: encoder mode 3 (both edges of both channels), full 16-bit range. */
    TIM3_ARR = 0xFFFFu;
    TIM3_CCMR1 = (1u << 0) | (1u << 8); /* CC1S = TI1, CC2S = TI2 */
    TIM3_CCER = 0;
    TIM3_SMCR = 3u;
    TIM3_CR1 = 1u;
    board.encoder_last = (uint16_t)TIM3_CNT;
    /* USART1 at 1 Mbaud from 84 MHz APB2: 84e6 / (16 * 1e6) = 5.25 -> 0x54. */
    USART_BRR = board.core_hz == 168000000u ? 0x54u : 0x10u;
    USART_CR1 = USART_CR1_UE | USART_CR1_TE | USART_CR1_RE | USART_CR1_RXNEIE;
    NVIC_ISER(USART1_IRQ / 32u) = 1u << (USART1_IRQ % 32u);
}

static void watchdog_start(void)
{
    /* LSI ~32 kHz, prescaler /4 (8 kHz), reload 80: ~10 ms. */
    IWDG_KR = 0xCCCCu;
    IWDG_KR = 0x5555u;
    IWDG_PR = 0u;
    IWDG_RLR = 80u;
    IWDG_KR = 0xAAAAu;
}

#if CR_BENCH
/* Step-cost benchmark (QEMU with -icount shift=0: one instruction per virtual ns). SysTick runs
 * free at the 168 MHz core clock without an interrupt; each tick's cost is read from it. The
 * shaft follows the test plant; the paper's best combination is rendered. Prints one JSON line
 * on USART1 and stops. */
#define BENCH_TICKS 20000u
#define BENCH_BINS 4096u
static uint16_t bench_hist[BENCH_BINS];

static void bench_print(const char *text)
{
    while (*text) {
        while (!(USART_SR & USART_SR_TXE)) {
        }
        USART_DR = (uint8_t)*text++;
    }
}

static void bench_number(uint32_t v)
{
    char digits[11];
    int n = 0;
    do {
        digits[n++] = (char)('0' + v % 10u);
        v /= 10u;
    } while (v && n < 10);
    char out[12];
    for (int i = 0; i < n; i++) {
        out[i] = digits[n - 1 - i];
    }
    out[n] = 0;
    bench_print(out);
}

#ifndef CR_BENCH_MODEL
#define CR_BENCH_MODEL 0
#endif
#if CR_BENCH_MODEL
/* The RENDER_MODEL parts of the model to render (cr_bench_parts[], CR_BENCH_PARTS), written by
 * benchmarks/firmware.py into build/bench_model/bench_model.h. */
#include "bench_model.h"

static void bench_feed(const uint8_t *frame, size_t n)
{
    uint8_t payload[CR_MAX_PAYLOAD];
    cr_decoder d;
    cr_decoder_init(&d);
    d.first = false;
    for (size_t i = 0; i < n; i++) {
        size_t len = cr_decoder_feed(&d, frame[i], payload);
        if (len > 0) {
            cr_fw_handle_payload(&fw, payload, len);
        }
    }
}

static void bench_model(void)
{
    uint8_t frame[CR_MAX_ENCODED + 1u];
    for (uint32_t i = 0; i < CR_BENCH_PARTS; i++) {
        bench_feed(frame, cr_msg_encode_render_model(&cr_bench_parts[i], frame, sizeof(frame)));
    }
}
#endif

static void bench(void)
{
    static const float values[CR_RENDER_FLOATS] = {
        0.0025f, 100.0f, 0.1f, 0.8f, 0.2f, 0.8f, 0.05f, 1.869984f, 2.80498f,
        3.6531e-5f, 0.0f, -0.35f, 2.4f, 12.0f, 0.1f, 50.0f, 20.0f};
    cr_msg_render_params params;
    params.seq = 1;
    memcpy(params.value, values, sizeof(values));
    params.motor_sign = 1;
    params.render_watchdog_ms = 1000u;
    uint8_t frame[CR_MAX_ENCODED + 1u];
    uint8_t payload[CR_MAX_PAYLOAD];
    cr_msg_render_control start = {2u, 1u};
    cr_msg_command beat = {1u, 0.0f, CR_CMD_ENABLE, 0u};
    cr_msg_hello_request hello = {2u, 1000u};
    size_t (*encoders[4])(const void *, uint8_t *, size_t) = {0};
    (void)encoders;
    const void *messages[4] = {&hello, &params, &start, &beat};
    for (int m = 0; m < 4; m++) {
#if CR_BENCH_MODEL
        if (m == 2) {
            bench_model(); /* after RENDER_PARAMS, before the start */
        }
#endif
        size_t n = m == 0   ? cr_msg_encode_hello_request(messages[0], frame, sizeof(frame))
                   : m == 1 ? cr_msg_encode_render_params(messages[1], frame, sizeof(frame))
                   : m == 2 ? cr_msg_encode_render_control(messages[2], frame, sizeof(frame))
                            : cr_msg_encode_command(messages[3], frame, sizeof(frame));
        cr_decoder d;
        cr_decoder_init(&d);
        d.first = false;
        for (size_t i = 0; i < n; i++) {
            size_t len = cr_decoder_feed(&d, frame[i], payload);
            if (len > 0) {
                cr_fw_handle_payload(&fw, payload, len);
            }
        }
    }
    SYST_RVR = 0xFFFFFFu;
    SYST_CVR = 0;
    SYST_CSR = 5u; /* processor clock, no interrupt */
    uint32_t worst = 0;
    uint32_t over = 0;
    for (uint32_t i = 0; i < BENCH_TICKS; i++) {
        if ((i % 1000u) == 0) {
            cr_fw_handle_payload(&fw, payload, 0); /* no-op: keeps the loop honest */
            beat.seq++;
            size_t n = cr_msg_encode_command(&beat, frame, sizeof(frame));
            cr_decoder d;
            cr_decoder_init(&d);
            d.first = false;
            for (size_t k = 0; k < n; k++) {
                size_t len = cr_decoder_feed(&d, frame[k], payload);
                if (len > 0) {
                    cr_fw_handle_payload(&fw, payload, len);
                }
            }
        }
        uint32_t before = SYST_CVR;
        cr_fw_tick(&fw);
        uint32_t after = SYST_CVR;
        uint32_t counts = (before - after) & 0xFFFFFFu;
        worst = counts > worst ? counts : worst;
        if (counts < BENCH_BINS) {
            bench_hist[counts]++;
        } else {
            over++;
        }
        board.tx_head = board.tx_tail = 0; /* samples are not the subject here */
    }
    uint32_t seen = 0;
    uint32_t median = 0;
    for (uint32_t c = 0; c < BENCH_BINS; c++) {
        seen += bench_hist[c];
        if (seen * 2u >= BENCH_TICKS) {
            median = c;
            break;
        }
    }
    bench_print("{\"ticks\": ");
    bench_number(BENCH_TICKS);
    bench_print(", \"systick_hz\": 168000000, \"worst_counts\": ");
    bench_number(worst);
    bench_print(", \"median_counts\": ");
    bench_number(median);
    bench_print(", \"over_bins\": ");
    bench_number(over);
    bench_print(", \"slip_events\": ");
    bench_number(fw.slip_events);
    bench_print(", \"faults\": ");
    bench_number(fw.faults);
    bench_print(", \"components\": ");
    bench_number(fw.render_model.count);
    bench_print("}\n");
    for (;;) {
    }
}
#endif

int main(void)
{
    cr_reset_cause cause = (RCC_CSR & RCC_CSR_IWDGRSTF) ? CR_RESET_WATCHDOG : CR_RESET_POWER_ON;
    RCC_CSR |= RCC_CSR_RMVF;
    clocks();
    peripherals();
    cr_fw_init(&fw, &config, &board, cause); /* output off, set-point mid-scale */
#if CR_BENCH
    bench();
#endif
    watchdog_start();
    SYST_RVR = board.core_hz / CR_TICK_HZ - 1u;
    SYST_CVR = 0;
    SYST_CSR = 7u; /* processor clock, interrupt, enable */
    for (;;) {
        cr_fw_poll(&fw);
        while (board.tx_tail != board.tx_head && (USART_SR & USART_SR_TXE)) {
            USART_DR = board.tx[board.tx_tail];
            board.tx_tail = (board.tx_tail + 1u) % TX_CAP;
        }
    }
}
